/* Broken bonds of the musen/elastic bond style as a local array (style MUSEN/BROKEN,
   created by `bond_style musen/elastic store/local ID N`): one row per bond broken since
   the last multiple of N steps, columns: step, id of the lower-id atom, id of the other.
   Read it with `dump ID all local N FILE f_ID[1] f_ID[2] f_ID[3]`, as the stock BPM
   bonds' store/local. Each broken bond is recorded once over all MPI ranks. */
#ifndef CORESHELL_FIX_MUSEN_BROKEN_H
#define CORESHELL_FIX_MUSEN_BROKEN_H

#include "fix.h"

namespace LAMMPS_NS {

class FixMusenBroken : public Fix {
 public:
  FixMusenBroken(class LAMMPS *, int, char **);
  ~FixMusenBroken() override;
  int setmask() override;
  void post_force(int) override;
  double memory_usage() override;

  void add(bigint step, tagint id1, tagint id2);

 private:
  int every;      // rows are published (and the count restarts) every this many steps
  int nrows;      // rows gathered since the last publication
  int nalloc;
  double **rows;
};

}    // namespace LAMMPS_NS

#endif
