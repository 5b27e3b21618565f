/* Per-bond state of the musen/elastic bond style, kept with the atoms.

   MUSEN's elastic bond is incremental: each bond carries its tangential overlap, its
   torsion and bending moments and the bond vector of the previous step (12 numbers), and
   its own initial length where its type's L0 is NULL (13 in all).
   This internal fix (style MUSEN/BOND/STATE, created by the bond style) holds them twice:
   per atom and bond slot, so they migrate with the atoms between MPI ranks (grow, copy,
   pack/unpack exchange), and aligned with LAMMPS's bond list (`bondstore`, in columns:
   bondstore[k][n] is number k of list entry n), where the bond style reads and updates
   them every step. Before atoms move between ranks
   (pre_exchange) the list copy is written back to the atoms; after the bond list is
   rebuilt (post_neighbor) it is read again. (On one rank nothing leaves: the list copy
   stays as it is over a rebuild, its entries' atom ids kept, and the new list, which
   LAMMPS builds from the same atoms in the same order less the broken bonds, takes the
   state of the entries it matches one by one; where one does not match, the state goes
   to the atoms by their ids and comes back as above.) Restart files carry the per-atom copy
   (restart_peratom; the list copy is written back first, in the global write_restart):
   the bond style creates this fix again under the same ID after read_restart, and LAMMPS
   hands it its atoms' state. */
#ifndef CORESHELL_FIX_MUSEN_BOND_STATE_H
#define CORESHELL_FIX_MUSEN_BOND_STATE_H

#include "fix.h"

namespace LAMMPS_NS {

class FixMusenBondState : public Fix {
 public:
  // Layout of one bond's state: tangential overlap [m], torsion moment [N m],
  // bending moment [N m], previous bond vector x_left - x_right [m], and the bond's own
  // initial length [m] (its centre distance at its first evaluation, for a bond type with
  // L0 NULL; 0 until then and for the other types).
  static constexpr int OVERLAP = 0, NORMAL_MOMENT = 3, TANGENTIAL_MOMENT = 6, PREV_BOND = 9, LENGTH0 = 12;
  static constexpr int NDATA = 13;
  // per atom and slot: the state and the partner's tag (whose bond the state is)
  static constexpr int STRIDE = NDATA + 1;

  FixMusenBondState(class LAMMPS *, int, char **);
  ~FixMusenBondState() override;
  int setmask() override;
  void init() override;
  void setup_pre_exchange() override;
  void pre_exchange() override;
  void setup_post_neighbor() override;
  void post_neighbor() override;
  void post_run() override;
  double memory_usage() override;

  void grow_arrays(int) override;
  void copy_arrays(int, int, int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  void write_restart(FILE *) override;
  void restart(char *) override;
  int pack_restart(int, double *) override;
  void unpack_restart(int, int) override;
  int size_restart(int) override;
  int maxsize_restart() override;

  double **bondstore;    // [NDATA][neighbor->nbondlist]: columns, so the bond style reads
                         // a batch of bonds' state as contiguous vectors
  long list_stamp;       // counts the bond lists bondstore was aligned with

 private:
  int maxbond;           // bond slots per atom (atom->bond_per_atom)
  int nmax_atom;         // rows of atomstate
  int nmax_list;         // rows of bondstore
  int list_valid;        // 1 if bondstore holds the current state
  double **atomstate;    // [atom->nmax][maxbond * STRIDE]
  // a rebuild on one rank: the list copy's entries' atom ids (left, right) and whether
  // each was live (type > 0), kept from pre_exchange to post_neighbor
  int deferred;
  int keep_over_rebuilds;    // 0: always through the atoms (CORESHELL_PLUGIN_BOND_STATE_VIA_ATOMS)
  int nold, nmax_old;
  tagint *old_left, *old_right;
  int *old_live;

  int slot(int i, tagint partner) const;
  void put(int i, tagint partner, int n);
  void store_to_atoms();
  void load_from_atoms();
  void keep_list();
  bool take_list();
  void store_kept_to_atoms();
};

}    // namespace LAMMPS_NS

#endif
