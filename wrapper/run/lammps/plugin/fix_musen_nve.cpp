/* See fix_musen_nve.h. */
#include "fix_musen_nve.h"
#include "musen_simd.h"

#include "atom.h"
#include "error.h"
#include "force.h"
#include "update.h"

using namespace LAMMPS_NS;
using namespace FixConst;

FixMusenNVE::FixMusenNVE(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg), dtv(0.0), dtf(0.0)
{
  if (narg != 3) error->all(FLERR, "Illegal fix musen/nve command: fix ID group musen/nve (no arguments)");
  if (!atom->radius_flag || !atom->rmass_flag || !atom->omega_flag || !atom->torque_flag)
    error->all(FLERR, "Fix musen/nve needs atoms with radius, mass, omega and torque (atom_style bpm/sphere)");
  time_integrate = 1;
}

int FixMusenNVE::setmask()
{
  return INITIAL_INTEGRATE | FINAL_INTEGRATE;
}

void FixMusenNVE::init()
{
  dtv = update->dt;
  dtf = 0.5 * update->dt * force->ftm2v;
  double *radius = atom->radius;
  int *mask = atom->mask;
  for (int i = 0; i < atom->nlocal; i++)
    if ((mask[i] & groupbit) && radius[i] == 0.0) error->one(FLERR, "Fix musen/nve requires extended particles");
  // LAMMPS's rotational BPM bond reads the orientations, which this fix does not integrate
  if (force->bond && force->bond_match("bpm/rotational"))
    error->all(FLERR, "Fix musen/nve does not integrate the orientations that bond_style bpm/rotational reads: "
                      "use fix nve/bpm/sphere with it");
}

void FixMusenNVE::reset_dt()
{
  dtv = update->dt;
  dtf = 0.5 * update->dt * force->ftm2v;
}

// Half a step of velocity and spin from the force and torque (nve/bpm/sphere's arithmetic;
// it updates x between the two, which changes nothing: x does not enter the spin update).
// Over the contiguous arrays, a sphere outside the group kept by a select (not a branch),
// so that the compiler kicks several spheres at once with the same bits.
namespace {
inline __attribute__((always_inline)) void kick_body(double *__restrict v, const double *__restrict f,
                                                     double *__restrict omega, const double *__restrict torque,
                                                     const double *__restrict radius, const double *__restrict rmass,
                                                     const int *__restrict mask, const int groupbit, const int n,
                                                     const double dtf)
{
  for (int i = 0; i < n; i++) {
    const int in = (mask[i] & groupbit) != 0;
    const double dtfm = dtf / rmass[i];
    const double particle_inertia = FixMusenNVE::INERTIA * (radius[i] * radius[i] * rmass[i]);
    const double dtirotate = dtf / particle_inertia;
    for (int k = 0; k < 3; k++) {
      const double vk = v[3 * i + k] + dtfm * f[3 * i + k];
      const double wk = omega[3 * i + k] + dtirotate * torque[3 * i + k];
      v[3 * i + k] = in ? vk : v[3 * i + k];
      omega[3 * i + k] = in ? wk : omega[3 * i + k];
    }
  }
}

#ifdef MUSEN_HAVE_AVX2
__attribute__((target("avx2"), MUSEN_SELECTS)) void kick_avx2(
    double *v, const double *f, double *omega, const double *torque, const double *radius, const double *rmass,
    const int *mask, const int groupbit, const int n, const double dtf)
{
  kick_body(v, f, omega, torque, radius, rmass, mask, groupbit, n, dtf);
}
#endif

__attribute__((MUSEN_SELECTS)) void kick_plain(double *v, const double *f, double *omega,
                                                              const double *torque, const double *radius,
                                                              const double *rmass, const int *mask,
                                                              const int groupbit, const int n, const double dtf)
{
  kick_body(v, f, omega, torque, radius, rmass, mask, groupbit, n, dtf);
}
}    // namespace

void FixMusenNVE::kick()
{
  int nlocal = atom->nlocal;
  if (igroup == atom->firstgroup) nlocal = atom->nfirst;
  if (nlocal <= 0) return;
  // (atom arrays are contiguous: v[i][k] is v[0][3 i + k])
  double *v = atom->v[0], *omega = atom->omega[0];
  const double *f = atom->f[0], *torque = atom->torque[0];
#ifdef MUSEN_HAVE_AVX2
  const bool avx2 = musen::use_avx2();
  if (avx2) {
    kick_avx2(v, f, omega, torque, atom->radius, atom->rmass, atom->mask, groupbit, nlocal, dtf);
    return;
  }
#endif
  kick_plain(v, f, omega, torque, atom->radius, atom->rmass, atom->mask, groupbit, nlocal, dtf);
}

// fix nve/bpm/sphere's initial_integrate without MathExtra::richardson_sphere
void FixMusenNVE::initial_integrate(int /*vflag*/)
{
  kick();
  double **x = atom->x;
  double **v = atom->v;
  int *mask = atom->mask;
  int nlocal = atom->nlocal;
  if (igroup == atom->firstgroup) nlocal = atom->nfirst;
  for (int i = 0; i < nlocal; i++) {
    if (mask[i] & groupbit) {
      x[i][0] += dtv * v[i][0];
      x[i][1] += dtv * v[i][1];
      x[i][2] += dtv * v[i][2];
    }
  }
}

void FixMusenNVE::final_integrate()
{
  kick();
}
