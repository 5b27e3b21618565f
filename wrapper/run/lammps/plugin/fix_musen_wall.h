/* fix ID group musen/wall E* G* e mu_s mu_r plane DIM SIDE POS [velocity V] [plane ...] [rolling_cap yes|no]

   MUSEN's particle-wall Hertz-Mindlin contact (CModelPWHertzMindlin::CalculatePW) with its
   rolling resistance, for planes: plane DIM (x, y or z) at POS [m], the spheres on its
   `lo` side (above it: normal +DIM) or its `hi` side (below it: normal -DIM), moving with
   the velocity V along DIM [m/s] (position POS + V t, t the simulation time). The
   coefficients are MUSEN's interaction properties of a sphere and the wall material: E*,
   G* [Pa], the restitution coefficient e, the sliding and rolling friction coefficients.
   Each sphere keeps one tangential overlap per plane (restart files carry them).

   Global vector (5 per plane, then 5): for plane k the force of the plane on the spheres
   (x, y, z) [N], the number of spheres touching it, the work it has done on them so far
   [J]; then the elastic energy of the wall contacts [J] and the energy dissipated so far
   by normal damping, tangential damping, sliding and rolling resistance [J]. Scalar: the
   elastic energy (fix_modify energy yes adds it to pe). See docs/plugin/fix_musen_wall.md. */
#ifndef CORESHELL_FIX_MUSEN_WALL_H
#define CORESHELL_FIX_MUSEN_WALL_H

#include "fix.h"
#include "musen_replay.h"

#include <vector>

namespace LAMMPS_NS {

class FixMusenWall : public Fix {
 public:
  FixMusenWall(class LAMMPS *, int, char **);
  ~FixMusenWall() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void post_force(int) override;
  void final_integrate() override;
  double compute_scalar() override;
  double compute_vector(int) override;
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

  static constexpr int PER_PLANE = 5;    // fx fy fz contacts work
  static constexpr int NSUM = 4;         // dissipated: normal, tangential, sliding, rolling

 private:
  struct Plane {
    int dim;            // 0, 1, 2
    double sign;        // +1: spheres on the lo side... normal +dim; -1: normal -dim
    double pos0;        // position at t = 0 [m]
    double velocity;    // [m/s] along dim
  };
  std::vector<Plane> planes;
  double estar, gstar, restitution, alpha, mu_s, mu_r;
  int nplanes;

  // [nmax][3 * nplanes + 6]: the tangential overlap per plane [m], then this fix's force
  // and torque on the sphere in the last step (given again by a setup at that step: a run
  // cut into pieces or continued from a restart file is the same run)
  double **history;
  int nmax_hist;
  int width;

  // this rank's running sums and the last step's values
  std::vector<double> local;    // PER_PLANE * nplanes: this step's force, contacts, running work
  double local_elastic;
  double sums[NSUM];
  std::vector<double> total;    // the vector summed over ranks (when asked)
  int total_valid;

  bigint last_step;
  bigint last_natoms;
  musen::ForceKeeper keeper;    // at which steps the last step's force is kept (musen_replay.h)

  // this step's dissipative forces and torques of the walls on each owned sphere, settled
  // into `sums` with the full-step velocities by final_integrate (musen_ledger.h)
  double **ledger;
  std::vector<int> touched;    // the spheres whose rows this step filled
  std::vector<int> near;       // apply(): the spheres near the plane at hand
  bigint ledger_step;
  double spring_now, spring_stored;    // this rank's share of the springs' (1/2) Kt |u_t|^2 [J]
  int pending;    // group bits of the integrators whose final kick comes after ours
  int cap;        // rolling_cap yes: the rolling torques stop a sphere's spin at most

  void apply(bool advance);
  bool can_replay() const;
  double time_now() const;
};

}    // namespace LAMMPS_NS

#endif
