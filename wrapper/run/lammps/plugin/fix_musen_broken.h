/* Broken bonds of the musen/elastic bond style as a local array (style MUSEN/BROKEN,
   created by `bond_style musen/elastic store/local ID N`): one row per bond broken since
   the last multiple of N steps, columns:
     1 step, 2 id of the lower-id atom, 3 id of the other,
     4 mode: the criteria that broke it, 1 normal (normal stress with bending), 2 shear
       (shear stress with torsion), 3 both in the same step,
     5 the normal stress of MUSEN's criterion s |F_n|/A + |M_t| D/(2I) [pressure units]
       (s = -1 in compression), 6 the shear one |F_t|/A + |M_n| D/(4I), at the breaking step.
   Read it with `dump ID all local N FILE f_ID[1] ... f_ID[6]`, as the stock BPM bonds'
   store/local. Each broken bond is recorded once over all MPI ranks.

   Global scalar: the elastic energy carried away by the bonds broken so far [energy
   units], each bond's stored energy (the bond style's, as it tallies into ebond) at the
   step it broke, summed over all ranks (f_ID in a variable; every step). Restart files
   carry it.

   Global vector of one: the bonds intact now (f_ID[1] in a variable, every step), each
   counted once over all ranks: the bonds of the atoms' bond lists with a type > 0 (broken: 0)
   (what `compute nbond/atom` summed and halved gives, without a per-atom array). */
#ifndef CORESHELL_FIX_MUSEN_BROKEN_H
#define CORESHELL_FIX_MUSEN_BROKEN_H

#include "fix.h"

namespace LAMMPS_NS {

class FixMusenBroken : public Fix {
 public:
  // the mode column: which of MUSEN's criteria held (bits, so both = 3)
  static constexpr int NORMAL = 1, SHEAR = 2;
  static constexpr int NCOLS = 6;

  FixMusenBroken(class LAMMPS *, int, char **);
  ~FixMusenBroken() override;
  int setmask() override;
  void post_force(int) override;
  double compute_scalar() override;
  double compute_vector(int) override;
  void write_restart(FILE *) override;
  void restart(char *) override;
  double memory_usage() override;

  // a bond broke: its row, and its stored energy [J] into the running sum
  void add(bigint step, tagint id1, tagint id2, int mode, double normal_stress, double tangential_stress,
           double energy);

 private:
  int every;      // rows are published (and the count restarts) every this many steps
  int nrows;      // rows gathered since the last publication
  int nalloc;
  double **rows;
  double energy;    // this rank's part of the energy of the bonds broken so far [J]
};

}    // namespace LAMMPS_NS

#endif
