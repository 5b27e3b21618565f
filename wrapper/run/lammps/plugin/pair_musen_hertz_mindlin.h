/* pair_style musen/hertz-mindlin
   pair_coeff I J E* G* e mu_s mu_r

   MUSEN's particle-particle Hertz-Mindlin contact (CModelPPHertzMindlin::CalculatePP,
   github.com/msolids/musen) as MUSEN computes it, with MUSEN's rolling resistance in the
   same pass: for two touching spheres (src = the lower atom id, dst the other) the
   Hertz normal force with MUSEN's damping, Mindlin's tangential spring on the carried
   tangential overlap (rotated into the contact plane, its length kept), MUSEN's damping
   of it, Coulomb's sliding limit, and on each sphere the rolling torque
   -mu_r |F_n,el| r omega/|omega| against its own spin. Coefficients per type pair are
   MUSEN's interaction properties: the effective Young's and shear moduli E*, G* [Pa],
   the restitution coefficient e, the sliding and the rolling friction coefficients.

   The elastic energy of the contacts is tallied (eng_vdwl, per atom); the energy
   dissipated so far by normal damping, by tangential damping, by sliding and by rolling
   resistance [J] is the pair's extra vector (compute pair musen/hertz-mindlin, c_ID[1..4]).
   See docs/plugin/pair_musen_hertz_mindlin.md. */
#ifndef CORESHELL_PAIR_MUSEN_HERTZ_MINDLIN_H
#define CORESHELL_PAIR_MUSEN_HERTZ_MINDLIN_H

#include "musen_replay.h"
#include "pair.h"

namespace LAMMPS_NS {

class PairMusenHertzMindlin : public Pair {
 public:
  PairMusenHertzMindlin(class LAMMPS *);
  ~PairMusenHertzMindlin() override;
  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  void init_list(int, class NeighList *) override;
  double init_one(int, int) override;
  void write_restart(FILE *) override;
  void read_restart(FILE *) override;
  void write_data(FILE *) override;
  void write_data_all(FILE *) override;
  void write_restart_settings(FILE *) override;
  void read_restart_settings(FILE *) override;
  double memory_usage() override;

 protected:
  double **estar, **gstar, **restitution, **alpha, **mu_s, **mu_r;
  double *maxrad;    // [ntypes + 1] largest radius of each type [m]
  int cap;           // rolling_cap yes: the rolling torque stops a sphere's spin at most (musen_ledger.h)
  char *id_state;
  class FixMusenContactState *state;
  struct ContactBatch *batch;    // columns of one batch of touching pairs (pair_musen_hertz_mindlin.cpp)
  musen::ForceKeeper keeper;     // at which steps the forces are kept for a setup (musen_replay.h)

  void allocate();
  void create_state();
  void save_last(double **before_f, double **before_t);
  bool can_replay() const;
};

}    // namespace LAMMPS_NS

#endif
