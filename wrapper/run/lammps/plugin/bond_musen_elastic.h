/* bond_style musen/elastic: MUSEN's elastic solid bond (ModelSBElastic), as MUSEN
   computes it. See README.md for the equations, the syntax and the conventions. */
#ifndef CORESHELL_BOND_MUSEN_ELASTIC_H
#define CORESHELL_BOND_MUSEN_ELASTIC_H

#include "bond.h"

#include <unordered_map>

namespace LAMMPS_NS {

class BondMusenElastic : public Bond {
 public:
  BondMusenElastic(class LAMMPS *);
  ~BondMusenElastic() override;
  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  double equilibrium_distance(int) override;
  void write_restart(FILE *) override;
  void read_restart(FILE *) override;
  void write_data(FILE *) override;
  double single(int, double, int, int, double &) override;

 private:
  // per bond type: binder Young's and shear modulus [Pa], bond diameter [m], initial
  // length [m] (0 for L0 NULL: each bond's own, from its first evaluation, kept in its
  // state), normal and tangential strength [Pa]; cross-section area [m^2] and second
  // moment of area [m^4] derived from the diameter
  double *youngs, *shear, *diameter, *length0, *sigma, *tau, *area, *inertia;
  static constexpr int NCOEF = 12;
  // [NCOEF][bond list entry]: E, G, D, L0, A, I, sigma, tau of its type, then what the
  // step computes of them alone (the torsion and bending stiffness times dt, the shear
  // stiffness, -A E: see derive), once per list rather than per step
  double **listcoef;
  int **listends;       // [2][bond list entry]: its left (lower atom id) and right atom
  int nmax_listcoef;
  long listcoef_stamp;    // the state fix's list_stamp when listcoef was filled
  double listcoef_dt;     // the time step derive used
  int first_lengths;    // 1 if some bond type has L0 NULL
  // 0 once every bond of the list has been advanced (its PrevBond is set): no bond in it is
  // in its first evaluation, and the loop need not look (1 again with each new list)
  int fresh_possible;
  int breakage;    // MUSEN's CONSIDER_BREAKAGE: 0 none, 1 standard, 2 alternative
  char *id_state, *id_broken;
  int broken_every;
  class FixMusenBondState *state;
  class FixMusenBroken *broken;
  struct BondBatch *batch;    // columns of one batch of bonds (bond_musen_elastic.cpp)

  // single(): the bond list entry of a bond (lower tag << 32 | upper tag -> entry),
  // rebuilt when the state fix aligns its columns with a new bond list
  std::unordered_map<long long, int> *entry_of;
  long entry_stamp;

  void allocate();
  void create_fixes();
  void count_first_lengths();
  void derive(int n, double dt);
  void break_bond(int n, int left, int right, int mode, double normal_stress, double tangential_stress, double r);
  // Elastic energy [J] of bond list entry n at centre distance r [m], from its state:
  // normal, tangential, torsion and bending parts into parts[4] if given.
  double stored_energy(int n, double r, double *parts = nullptr) const;
  void batch_energy(struct BondBatch &, int first, int nb) const;
};

}    // namespace LAMMPS_NS

#endif
