/* Contact history of pair_style musen/hertz-mindlin, kept with the atoms.

   MUSEN's Hertz-Mindlin contact carries one vector per touching pair: its tangential
   overlap u_t [m], reset when the spheres part. The wheel's LAMMPS ships no
   fix_neigh_history.h, so this internal fix (style MUSEN/CONTACT/STATE, created by the
   pair style) keeps it the same way: between reneighbourings aligned with the pair
   style's half neighbour list (`pairstore`, three numbers per list entry, found by
   `first[i] + jj`), and per atom (the partner's tag and the vector, for each touching
   partner) when atoms move between ranks, are sorted, or are written to a restart file.
   Before reneighbouring (pre_exchange) the list copy is written to both atoms of each
   touching pair that this rank owns; after the list is rebuilt (post_neighbor) each entry
   looks its partner up in its atom's row. A pair of an owned and a ghost atom is in both
   ranks' lists only with newton_pair off, which the pair style therefore requires where
   there are ghost atoms (more than one rank, periodic boundaries).

   u_t is stored the way MUSEN's source (src) sphere sees the contact, src being the lower
   atom id, so both atoms keep the same numbers and every rank computes a pair the same
   way round. The fix also holds the pair style's running sums of dissipated energy, so a
   restart carries them on, and settles the step's dissipated work into them once the
   step's velocities are known (final_integrate; musen_ledger.h says why). */
#ifndef CORESHELL_FIX_MUSEN_CONTACT_STATE_H
#define CORESHELL_FIX_MUSEN_CONTACT_STATE_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

class FixMusenContactState : public Fix {
 public:
  static constexpr int NVALUE = 3;             // u_t
  static constexpr int ENTRY = NVALUE + 1;     // per partner: tag, u_t
  static constexpr int NSUM = 4;               // dissipated energies, see the pair style
  static constexpr int LAST = 6;               // the last step's force and torque

  FixMusenContactState(class LAMMPS *, int, char **);
  ~FixMusenContactState() override;
  int setmask() override;
  void init() override;
  void final_integrate() override;
  void setup_pre_exchange() override;
  void pre_exchange() override;
  void min_pre_exchange() override;
  void setup_post_neighbor() override;
  void post_neighbor() override;
  void min_post_neighbor() override;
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

  class NeighList *list;    // the pair style's half list (set by the pair style)
  double *pairstore;        // [3 * entries of list]: u_t of each list entry
  int *first;               // [nlocal]: first entry of atom i in pairstore (units of 3)
  // the list's entries in pairstore's order, flat (one walk without a loop per atom, whose
  // irregular ends a branch predictor misses): entry k is the pair (pair_ij[2k], pair_ij[2k+1])
  int *pair_ij;
  int npair;
  // The pair style's near list within that list: the entries whose pairs were within a
  // margin of touching, or carried an overlap, when it was made, and every sphere's
  // position then (owned and ghost); void (near_valid 0) with every new list and run.
  std::vector<int> near;
  std::vector<double> near_x;
  int near_valid;
  double sums[NSUM];        // this rank's running sums of dissipated energy [J]
  // The pair style's forces and torques on each atom in the last step (6 per atom), with
  // the atoms (sorting, exchange, restart files), and the step they belong to: a setup at
  // that step gives them again (MUSEN's damping and rolling use the half-step velocities
  // that a setup no longer has), so a run cut into pieces, or continued from a restart
  // file, is the same run.
  double **lastft;
  bigint last_step;
  bigint last_natoms;
  // The pair style's dissipative forces and torques of this step, per owned atom
  // (musen_ledger.h), settled into `sums` by final_integrate with the full-step velocities;
  // `ledger_step` is the step they belong to. Within one step only: not exchanged.
  // The rows are zero between steps: the pair style fills those of its owned atoms that
  // touch another (`ledger_rows`), final_integrate settles and clears them.
  double **ledger;
  bigint ledger_step;
  // the owned atoms whose rows this step filled, each once: ledger_rows[0..ledger_nrows)
  // (room for every atom and one more)
  std::vector<int> ledger_rows;
  int ledger_nrows;
  // atom i's row is to be filled: listed once, in the order first touched (a sphere has
  // several contacts; settling a row per contact cost a tenth of a late step). Without a
  // branch: which sphere a contact touches first is too irregular to predict.
  void ledger_touch(int i)
  {
    ledger_rows[ledger_nrows] = i;
    ledger_nrows += 1 - ledger_listed[i];
    ledger_listed[i] = 1;
  }
  // the list emptied (its rows settled or cleared)
  void ledger_forget()
  {
    for (int k = 0; k < ledger_nrows; k++) ledger_listed[ledger_rows[k]] = 0;
    ledger_nrows = 0;
  }
  // this rank's share of the tangential springs' stored energy, (1/2) Kt |u_t|^2 [J]:
  // this step's (the pair style sums it) and when the ledger was last settled
  double spring_now, spring_stored;

 private:
  int maxpartner;        // entries per atom row
  int nlocal_neigh;      // owned atoms when the list was built
  int nmax_atom;         // rows of atomstate
  int nmax_first;
  long nmax_pair;
  int list_valid;        // 1 if pairstore holds the current state
  int pending;           // group bits of the integrators whose final kick comes after ours
  double **atomstate;    // [nmax][1 + ENTRY * maxpartner]: count, then (tag, u_t) entries
  int *ledger_listed;    // [nmax]: 1 where the atom is in ledger_rows (0 between steps)

  void widen(int);
  void append(int i, tagint partner, const double *u);
  void store_to_atoms();
  void load_from_atoms();
};

}    // namespace LAMMPS_NS

#endif
