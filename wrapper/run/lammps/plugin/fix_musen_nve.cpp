/* See fix_musen_nve.h. */
#include "fix_musen_nve.h"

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
void FixMusenNVE::kick()
{
  double **v = atom->v;
  double **f = atom->f;
  double **omega = atom->omega;
  double **torque = atom->torque;
  double *radius = atom->radius;
  double *rmass = atom->rmass;
  int *mask = atom->mask;
  int nlocal = atom->nlocal;
  if (igroup == atom->firstgroup) nlocal = atom->nfirst;

  for (int i = 0; i < nlocal; i++) {
    if (mask[i] & groupbit) {
      const double dtfm = dtf / rmass[i];
      v[i][0] += dtfm * f[i][0];
      v[i][1] += dtfm * f[i][1];
      v[i][2] += dtfm * f[i][2];
      const double particle_inertia = INERTIA * (radius[i] * radius[i] * rmass[i]);
      const double dtirotate = dtf / particle_inertia;
      omega[i][0] += dtirotate * torque[i][0];
      omega[i][1] += dtirotate * torque[i][1];
      omega[i][2] += dtirotate * torque[i][2];
    }
  }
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
