/* The energy MUSEN's contact laws dissipate, counted as the work their damping forces and
   rolling torques do on the spheres in the integrator's two half-kicks.

   MUSEN's damping and rolling resistance are computed from the half-step velocities
   v(n+1/2) (the velocity-Verlet step: kick, drift, forces, kick). Their power taken at that
   velocity is not the energy they take out of the spheres when the motion reverses within
   a step (a rolling torque whose sign follows the half-step spin, a damped contact that
   chatters at a platen): then F(n+1) . v(n+1/2) dt counts up to several times what the
   kicks remove. The force F(n+1) acts in two half-kicks, the last of step n+1 (from
   v(n+1/2) to v(n+1)) and the first of step n+2 (from v(n+1) to v(n+3/2), with the same
   force); the kinetic energy they change is

     (dt/2) F . (v(n+1/2) + v(n+1))/2 + (dt/2) F . (v(n+1) + v(n+3/2))/2 = F . v(n+1) dt

   (v(n+1/2) = v(n+1) - dt F/2m and v(n+3/2) = v(n+1) + dt F/2m; the same for the spin and
   the torque), exactly, whatever the motion does: the work of a dissipative force is its
   force times the full-step velocity of the sphere it acts on. The kernels keep each
   sphere's dissipative forces and torques of the step in a ledger row; at the end of the
   step (v(n+1) known) the rows are settled into the running sums. A moving wall supplies
   the part F . V dt of that work itself (its velocity V), which the row keeps as a number.

   The tangential spring (MUSEN's incremental overlap, Kt following the normal overlap,
   capped by friction) is settled the same way: what its force does on the spheres in the
   kicks, less the change of what it stores, (1/2) Kt |u_t|^2 summed over the contacts, is
   the energy it took out: sliding, and the spring's own non-conservation (its stiffness
   changes with the overlap; its moment arms are the radii, its contact velocity the
   contact point's), so that the tangential contact's account is exact.

   Row of 21 per sphere: normal damping force (3) and its power against the walls (1),
   tangential damping force (3), its torque (3) and power against the walls (1), rolling
   torque (3), the tangential spring's force (3), its torque (3) and power against the
   walls (1). */
#ifndef CORESHELL_MUSEN_LEDGER_H
#define CORESHELL_MUSEN_LEDGER_H

#include "fix.h"
#include "modify.h"

#include <cmath>

namespace musen {

namespace ledger {
constexpr int WIDTH = 21;
constexpr int NORMAL = 0, NORMAL_WALL = 3, TANGENTIAL = 4, TANGENTIAL_TORQUE = 7, TANGENTIAL_WALL = 10, ROLLING = 11,
              SPRING = 14, SPRING_TORQUE = 17, SPRING_WALL = 20;

inline void add3(double *row, int at, const double *v, double scale = 1.0)
{
  row[at] += scale * v[0];
  row[at + 1] += scale * v[1];
  row[at + 2] += scale * v[2];
}

// A row zeroed (unrolled: a loop of 21 costs a mispredicted exit per row).
inline void clear_row(double *r)
{
#pragma GCC unroll 21
  for (int c = 0; c < WIDTH; c++) r[c] = 0.0;
}

// The rows of the spheres settled into the running sums of dissipated energy [J] and
// cleared for the next step (one pass: the rows are zero between steps): the spheres
// `list[0..n)` (a sphere listed twice is settled once: its row is zero the second
// time). sums[0] normal damping, sums[1]
// tangential damping, sums[3] rolling resistance, sums[2] the tangential spring's loss
// (sliding): its work on the spheres less the change from `stored` (its energy when last
// settled, updated to `now`).
// Called at the end of a step's final kick: v and omega are v(n+1), w(n+1). A sphere
// whose integrator has not yet kicked it (its fix comes later in the fix list; `pending`
// is that integrator's group bits) gets the kick predicted: v + (dt/2) f/m and
// w + (dt/2) t/I, I = (2/5) m r^2, the velocity-Verlet kick of fix nve/sphere, musen/nve
// and nve/bpm/sphere.
inline void settle(double **rows, const int *list, int n, double **v, double **omega, double **f, double **torque,
                   const double *rmass, const double *radius, const int *mask, int pending, double dtf, double dt,
                   double now, double &stored, double *sums)
{
  double normal = 0.0, tangential = 0.0, rolling = 0.0, spring = 0.0;
  for (int k = 0; k < n; k++) {
    const int i = list[k];
    double *r = rows[i];
    double vi[3] = {v[i][0], v[i][1], v[i][2]}, wi[3] = {omega[i][0], omega[i][1], omega[i][2]};
    if (mask[i] & pending) {
      const double dtfm = dtf / rmass[i], dtirot = dtf / (0.4 * radius[i] * radius[i] * rmass[i]);
      for (int c = 0; c < 3; c++) {
        vi[c] += dtfm * f[i][c];
        wi[c] += dtirot * torque[i][c];
      }
    }
    normal += r[NORMAL] * vi[0] + r[NORMAL + 1] * vi[1] + r[NORMAL + 2] * vi[2] - r[NORMAL_WALL];
    tangential += r[TANGENTIAL] * vi[0] + r[TANGENTIAL + 1] * vi[1] + r[TANGENTIAL + 2] * vi[2] +
        r[TANGENTIAL_TORQUE] * wi[0] + r[TANGENTIAL_TORQUE + 1] * wi[1] + r[TANGENTIAL_TORQUE + 2] * wi[2] -
        r[TANGENTIAL_WALL];
    rolling += r[ROLLING] * wi[0] + r[ROLLING + 1] * wi[1] + r[ROLLING + 2] * wi[2];
    spring += r[SPRING] * vi[0] + r[SPRING + 1] * vi[1] + r[SPRING + 2] * vi[2] + r[SPRING_TORQUE] * wi[0] +
        r[SPRING_TORQUE + 1] * wi[1] + r[SPRING_TORQUE + 2] * wi[2] - r[SPRING_WALL];
    clear_row(r);
  }
  // the work done on the spheres is the energy taken from them with the other sign
  sums[0] -= normal * dt;
  sums[1] -= tangential * dt;
  sums[3] -= rolling * dt;
  sums[2] -= spring * dt + (now - stored);
  stored = now;
}

// Rows cleared without settling (after a setup, which fills them for the rolling cap).
inline void clear(double **rows, const int *list, int n)
{
  for (int k = 0; k < n; k++) {
    double *r = rows[list[k]];
    clear_row(r);
  }
}

// The rolling cap: MUSEN's rolling torques on a sphere all point against its spin, with a
// constant size each; where their sum could stop the spin within a step, I |w| / dt
// (I = 2/5 m r^2; the step applies the torque for dt), they overshoot and chatter. Capped,
// the torque `add` (a kernel's rolling torque on the sphere this step, not yet applied)
// is scaled so that it and `already` (what other kernels gave it this step, the same
// direction) together stop the spin at most. Returns the scale (1: under the cap).
inline double rolling_cap(const double *add, const double *already, const double *w, double mass, double r, double dt)
{
  const double need = std::sqrt(add[0] * add[0] + add[1] * add[1] + add[2] * add[2]);
  if (need == 0.0) return 1.0;
  const double limit = 0.4 * mass * r * r * std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]) / dt;
  const double have = std::sqrt(already[0] * already[0] + already[1] * already[1] + already[2] * already[2]);
  const double room = limit - have;
  if (room >= need) return 1.0;
  return room > 0.0 ? room / need : 0.0;
}

// The group bits of the time integrators after `self` in the fix list: their final kick
// comes after self's final_integrate.
inline int later_integrators(LAMMPS_NS::Modify *modify, const LAMMPS_NS::Fix *self)
{
  int bits = 0;
  bool seen = false;
  for (auto *fix : modify->get_fix_list()) {
    if (fix == self) seen = true;
    else if (seen && fix->time_integrate) bits |= fix->groupbit;
  }
  return bits;
}
}    // namespace ledger

}    // namespace musen

#endif
