/* See fix_musen_rolling.h and README.md. */
#include "fix_musen_rolling.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "region.h"
#include "update.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {
constexpr double MIN_SIGNIFICANT = 1e-100;    // MUSEN's CVector3::IsSignificant for doubles

// MUSEN's elastic normal force of a Hertz contact: (2/3) delta Kn, Kn = 2 E* sqrt(R* delta)
inline double hertz_elastic(double estar, double rstar, double overlap)
{
  const double kn = 2 * estar * sqrt(rstar * overlap);
  return overlap * kn * 2. / 3.;
}
}    // namespace

FixMusenRolling::FixMusenRolling(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), cap(0), list(nullptr), nmax_load(0), load(nullptr), nmax(0), last_torque(nullptr), last_tag(nullptr), last_step(-1),
    last_nlocal(-1)
{
  comm_reverse = 1;    // loads of ghost spheres go back to their owners
  if (narg < 5) error->all(FLERR, "Illegal fix musen/rolling command: fix ID group musen/rolling mu_r E_pp ...");
  friction = utils::numeric(FLERR, arg[3], false, lmp);
  estar_pp = utils::numeric(FLERR, arg[4], false, lmp);
  if (friction < 0.0) error->all(FLERR, "Illegal fix musen/rolling command: mu_r must be >= 0, got {}", arg[3]);
  if (!(estar_pp > 0.0)) error->all(FLERR, "Illegal fix musen/rolling command: E_pp must be > 0, got {}", arg[4]);
  int iarg = 5;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "zlo") == 0 || strcmp(arg[iarg], "zhi") == 0) {
      if (iarg + 3 > narg) error->all(FLERR, "Illegal fix musen/rolling command: {} needs Z and E_w", arg[iarg]);
      Plane p;
      p.z = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      p.sign = strcmp(arg[iarg], "zlo") == 0 ? 1.0 : -1.0;
      p.estar = utils::numeric(FLERR, arg[iarg + 2], false, lmp);
      if (!(p.estar > 0.0)) error->all(FLERR, "Illegal fix musen/rolling command: E_w must be > 0");
      planes.push_back(p);
      iarg += 3;
    } else if (strcmp(arg[iarg], "cap") == 0) {
      if (iarg + 2 > narg) error->all(FLERR, "Illegal fix musen/rolling command: cap needs yes or no");
      cap = utils::logical(FLERR, arg[iarg + 1], false, lmp);
      iarg += 2;
    } else if (strcmp(arg[iarg], "region") == 0) {
      if (iarg + 3 > narg) error->all(FLERR, "Illegal fix musen/rolling command: region needs an ID and E_w");
      Wall w;
      w.id = arg[iarg + 1];
      w.region = nullptr;
      w.estar = utils::numeric(FLERR, arg[iarg + 2], false, lmp);
      if (!(w.estar > 0.0)) error->all(FLERR, "Illegal fix musen/rolling command: E_w must be > 0");
      regions.push_back(w);
      iarg += 3;
    } else {
      error->all(FLERR, "Illegal fix musen/rolling keyword: {}", arg[iarg]);
    }
  }
}

FixMusenRolling::~FixMusenRolling()
{
  memory->destroy(last_torque);
  memory->destroy(last_tag);
  memory->destroy(load);
}

int FixMusenRolling::setmask()
{
  return POST_FORCE;
}

void FixMusenRolling::init()
{
  if (!atom->radius_flag || !atom->omega_flag || !atom->torque_flag)
    error->all(FLERR, "Fix musen/rolling needs atoms with radius, omega and torque");
  for (auto &w : regions) {
    w.region = domain->get_region_by_id(w.id);
    if (!w.region) error->all(FLERR, "Fix musen/rolling: region {} does not exist", w.id);
  }
  // each pair once (the granular pair style's list): the Hertz force of a contact is
  // the same number seen from either sphere, so it is computed once and added to both
  neighbor->add_request(this, NeighConst::REQ_SIZE);
}

void FixMusenRolling::init_list(int /*id*/, NeighList *ptr)
{
  list = ptr;
}

void FixMusenRolling::setup(int /*vflag*/)
{
  // A new run at the step the last one ended: the torques of that step again.
  if (update->ntimestep == last_step && atom->nlocal == last_nlocal) {
    double **torque = atom->torque;
    tagint *tag = atom->tag;
    int *mask = atom->mask;
    bool same = true;
    for (int i = 0; i < atom->nlocal && same; i++) same = last_tag[i] == tag[i];
    if (same) {
      for (int i = 0; i < atom->nlocal; i++)
        if (mask[i] & groupbit)
          for (int k = 0; k < 3; k++) torque[i][k] += last_torque[i][k];
      return;
    }
  }
  apply(false);
}

void FixMusenRolling::post_force(int /*vflag*/)
{
  apply(true);
}

void FixMusenRolling::apply(bool store)
{
  double **x = atom->x;
  double **omega = atom->omega;
  double **torque = atom->torque;
  double *radius = atom->radius;
  int *mask = atom->mask;
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;

  if (store && atom->nmax > nmax) {
    nmax = atom->nmax;
    memory->destroy(last_torque);
    memory->destroy(last_tag);
    memory->create(last_torque, nmax, 3, "musen/rolling:last_torque");
    memory->create(last_tag, nmax, "musen/rolling:last_tag");
  }
  for (auto &w : regions) w.region->prematch();

  if (store)
    for (int i = 0; i < nlocal; i++) {
      last_torque[i][0] = last_torque[i][1] = last_torque[i][2] = 0.0;
      last_tag[i] = tag[i];
    }

  // the sphere pairs' part of each sphere's load, over the half list
  const int nall = nlocal + atom->nghost;
  if (nall > nmax_load) {
    nmax_load = atom->nmax > nall ? atom->nmax : nall;
    memory->destroy(load);
    memory->create(load, nmax_load, "musen/rolling:load");
  }
  for (int i = 0; i < nall; i++) load[i] = 0.0;
  const int inum = list->inum;
  int *ilist = list->ilist;
  int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const double xi = x[i][0], yi = x[i][1], zi = x[i][2], ri = radius[i];
    int *jlist = firstneigh[i];
    for (int jj = 0; jj < numneigh[i]; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const double dx = xi - x[j][0], dy = yi - x[j][1], dz = zi - x[j][2];
      const double rsq = dx * dx + dy * dy + dz * dz;
      const double radsum = ri + radius[j];
      if (rsq >= radsum * radsum) continue;
      const double overlap = radsum - sqrt(rsq);
      const double fn = hertz_elastic(estar_pp, ri * radius[j] / radsum, overlap);
      load[i] += fn;
      load[j] += fn;
    }
  }
  // with newton_pair on a pair with a ghost sphere is in one rank's list only
  if (force->newton_pair) comm->reverse_comm(this);

  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    const double *w = omega[i];
    if (!(fabs(w[0]) > MIN_SIGNIFICANT || fabs(w[1]) > MIN_SIGNIFICANT || fabs(w[2]) > MIN_SIGNIFICANT)) continue;
    const double ri = radius[i];
    double sum = load[i];
    for (const auto &p : planes) {
      const double gap = p.sign * (x[i][2] - p.z);
      const double overlap = ri - fabs(gap);
      if (gap >= 0.0 && overlap > 0.0) sum += hertz_elastic(p.estar, ri, overlap);
    }
    for (const auto &wall : regions) {
      Region *region = wall.region;
      if (!region->match(x[i][0], x[i][1], x[i][2])) continue;
      const int n = region->surface(x[i][0], x[i][1], x[i][2], ri);
      for (int c = 0; c < n; c++) {
        const double overlap = ri - region->contact[c].r;
        if (overlap > 0.0) sum += hertz_elastic(wall.estar, ri, overlap);
      }
    }
    if (sum == 0.0) continue;
    const double wlen = sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    double scale = -friction * sum * ri / wlen;
    if (cap) {
      // MUSEN's torque has a constant size and follows the spin's sign: on a sphere whose
      // spin it can stop within a step it overshoots and chatters (the spin frozen at an
      // arbitrary value, the torque flipping every step). Capped, it stops the spin at
      // most: |T| dt <= I |w| (I = 0.4 m r^2; the step applies the torque for dt).
      const double limit = 0.4 * atom->rmass[i] * ri * ri / update->dt;
      if (-scale > limit) scale = -limit;
    }
    for (int k = 0; k < 3; k++) {
      const double t = w[k] * scale;
      torque[i][k] += t;
      if (store) last_torque[i][k] = t;
    }
  }
  if (store) {
    last_step = update->ntimestep;
    last_nlocal = nlocal;
  }
}

int FixMusenRolling::pack_reverse_comm(int n, int first, double *buf)
{
  for (int i = 0; i < n; i++) buf[i] = load[first + i];
  return n;
}

void FixMusenRolling::unpack_reverse_comm(int n, int *list, double *buf)
{
  for (int i = 0; i < n; i++) load[list[i]] += buf[i];
}

double FixMusenRolling::memory_usage()
{
  return (double) nmax * (3 * sizeof(double) + sizeof(tagint)) + (double) nmax_load * sizeof(double);
}
