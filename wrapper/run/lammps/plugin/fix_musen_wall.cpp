/* See fix_musen_wall.h and docs/plugin/fix_musen_wall.md.

   CModelPWHertzMindlin::CalculatePW (MUSEN, Models/ParticleWall/PWHertzMindlin) step by
   step for a plane wall: the contact point is the centre's projection on the plane, rc
   the vector from it to the centre, the wall's normal points to the spheres' side. */
#include "fix_musen_wall.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "update.h"

#include "fix_musen_contact_state.h"
#include "modify.h"
#include "musen_ledger.h"
#include "musen_vector.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

using namespace musen;

FixMusenWall::FixMusenWall(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), nplanes(0), history(nullptr), nmax_hist(0), width(0), local_elastic(0.0), total_valid(0),
    last_step(-1), last_natoms(-1), ledger(nullptr), ledger_step(-1), spring_now(0.0), spring_stored(0.0), pending(0), cap(0)
{
  const char *usage =
      "fix ID group musen/wall E* G* e mu_s mu_r plane x|y|z lo|hi POS [velocity V] ... [rolling_cap yes|no]";
  if (narg < 8) error->all(FLERR, "Illegal fix musen/wall command: {}", usage);
  estar = utils::numeric(FLERR, arg[3], false, lmp);
  gstar = utils::numeric(FLERR, arg[4], false, lmp);
  restitution = utils::numeric(FLERR, arg[5], false, lmp);
  mu_s = utils::numeric(FLERR, arg[6], false, lmp);
  mu_r = utils::numeric(FLERR, arg[7], false, lmp);
  if (!(estar > 0.0)) error->all(FLERR, "Illegal fix musen/wall command: E* must be > 0, got {}", arg[3]);
  if (!(gstar > 0.0)) error->all(FLERR, "Illegal fix musen/wall command: G* must be > 0, got {}", arg[4]);
  if (!(restitution > 0.0 && restitution <= 1.0))
    error->all(FLERR, "Illegal fix musen/wall command: the restitution coefficient e must be in (0, 1], got {}", arg[5]);
  if (!(mu_s >= 0.0)) error->all(FLERR, "Illegal fix musen/wall command: mu_s must be >= 0, got {}", arg[6]);
  if (!(mu_r >= 0.0)) error->all(FLERR, "Illegal fix musen/wall command: mu_r must be >= 0, got {}", arg[7]);
  alpha = alpha_of(restitution);

  int iarg = 8;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "plane") == 0) {
      if (iarg + 4 > narg) error->all(FLERR, "Illegal fix musen/wall command: plane needs DIM SIDE POS: {}", usage);
      Plane p;
      const char *dim = arg[iarg + 1];
      if (strcmp(dim, "x") == 0) p.dim = 0;
      else if (strcmp(dim, "y") == 0) p.dim = 1;
      else if (strcmp(dim, "z") == 0) p.dim = 2;
      else error->all(FLERR, "Illegal fix musen/wall command: plane dimension must be x, y or z, got {}", dim);
      if (strcmp(arg[iarg + 2], "lo") == 0) p.sign = 1.0;
      else if (strcmp(arg[iarg + 2], "hi") == 0) p.sign = -1.0;
      else error->all(FLERR, "Illegal fix musen/wall command: plane side must be lo or hi, got {}", arg[iarg + 2]);
      p.pos0 = utils::numeric(FLERR, arg[iarg + 3], false, lmp);
      p.velocity = 0.0;
      iarg += 4;
      if (iarg < narg && strcmp(arg[iarg], "velocity") == 0) {
        if (iarg + 2 > narg) error->all(FLERR, "Illegal fix musen/wall command: velocity needs a value");
        p.velocity = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
        iarg += 2;
      }
      planes.push_back(p);
    } else if (strcmp(arg[iarg], "rolling_cap") == 0) {
      if (iarg + 2 > narg) error->all(FLERR, "Illegal fix musen/wall command: rolling_cap needs yes or no");
      cap = utils::logical(FLERR, arg[iarg + 1], false, lmp);
      iarg += 2;
    } else {
      error->all(FLERR, "Illegal fix musen/wall keyword: {} ({})", arg[iarg], usage);
    }
  }
  nplanes = (int) planes.size();
  if (nplanes == 0) error->all(FLERR, "Illegal fix musen/wall command: no plane ({})", usage);

  scalar_flag = 1;
  global_freq = 1;
  extscalar = 1;
  vector_flag = 1;
  size_vector = PER_PLANE * nplanes + 1 + NSUM;
  extvector = 1;
  energy_global_flag = 1;
  restart_global = 1;
  restart_peratom = 1;
  width = 3 * nplanes + 6;
  maxexchange = width;
  local.assign(PER_PLANE * nplanes, 0.0);
  total.assign(size_vector, 0.0);
  for (double &s : sums) s = 0.0;

  grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  atom->add_callback(Atom::RESTART);
}

FixMusenWall::~FixMusenWall()
{
  atom->delete_callback(id, Atom::GROW);
  atom->delete_callback(id, Atom::RESTART);
  memory->destroy(history);
  memory->destroy(ledger);
}

int FixMusenWall::setmask()
{
  return POST_FORCE | FINAL_INTEGRATE;
}

void FixMusenWall::init()
{
  if (!atom->radius_flag || !atom->rmass_flag || !atom->omega_flag || !atom->torque_flag)
    error->all(FLERR, "Fix musen/wall needs atoms with radius, mass, omega and torque (atom_style sphere or bpm/sphere)");
  if (update->whichflag == 2)
    error->all(FLERR, "Fix musen/wall cannot be minimized: its tangential force depends on the path; use run");
  pending = ledger::later_integrators(modify, this);
}

// The step's damping and rolling work, with the full-step velocities (musen_ledger.h).
void FixMusenWall::final_integrate()
{
  if (ledger_step != update->ntimestep) return;
  ledger::settle(ledger, touched.data(), (int) touched.size(), atom->v, atom->omega, atom->f, atom->torque,
                 atom->rmass, atom->radius, atom->mask, pending, 0.5 * update->dt * force->ftm2v, update->dt,
                 spring_now, spring_stored, sums);
  touched.clear();
  ledger_step = -1;
  total_valid = 0;
}

double FixMusenWall::time_now() const
{
  return update->atime + (update->ntimestep - update->atimestep) * update->dt;
}

void FixMusenWall::setup(int /*vflag*/)
{
  if (can_replay()) {
    double **f = atom->f, **torque = atom->torque;
    const int last = 3 * nplanes;
    for (int i = 0; i < atom->nlocal; i++)
      for (int k = 0; k < 3; k++) {
        f[i][k] += history[i][last + k];
        torque[i][k] += history[i][last + 3 + k];
      }
    total_valid = 0;
    return;
  }
  apply(false);
}

void FixMusenWall::post_force(int /*vflag*/)
{
  apply(true);
}

bool FixMusenWall::can_replay() const
{
  return update->ntimestep == last_step && atom->natoms == last_natoms;
}

void FixMusenWall::apply(bool advance)
{
  double **x = atom->x, **v = atom->v, **f = atom->f, **omega = atom->omega, **torque = atom->torque;
  double *radius = atom->radius, *rmass = atom->rmass;
  int *mask = atom->mask;
  const int nlocal = atom->nlocal;
  const double dt = update->dt;
  const double t = time_now();
  const int last = 3 * nplanes;

  // this step's force and torque, kept for a setup at this step where one can follow it
  // (musen_replay.h)
  const bool keep = advance && keeper.due(lmp);
  if (keep)
    for (int i = 0; i < nlocal; i++) {
      double *h = history[i] + last;
      h[0] = h[1] = h[2] = h[3] = h[4] = h[5] = 0.0;
    }
  // The ledger's rows are zero between steps: the spheres touching a plane (`touched`)
  // fill theirs, final_integrate settles and clears them (a setup fills them too, for the
  // rolling cap, and clears them after).
  touched.clear();
  if (advance) ledger_step = update->ntimestep;
  // with the cap, the pair style's rolling torques of this step count against it too
  double **pair_rows = nullptr;
  if (cap) {
    auto *contact = dynamic_cast<FixMusenContactState *>(modify->get_fix_by_id("MUSEN_CONTACT_STATE"));
    if (contact && force->pair_match("musen/hertz-mindlin", 1)) pair_rows = contact->ledger;
  }
  for (int p = 0; p < nplanes; p++)
    for (int k = 0; k < 4; k++) local[PER_PLANE * p + k] = 0.0;    // the work runs on
  local_elastic = 0.0;
  double spring_total = 0.0;

  for (int p = 0; p < nplanes; p++) {
    const Plane &pl = planes[p];
    const double pos = pl.pos0 + pl.velocity * t;
    double nvec[3] = {0.0, 0.0, 0.0};    // NormalVector(): towards the spheres
    nvec[pl.dim] = pl.sign;
    double vwall[3] = {0.0, 0.0, 0.0};
    vwall[pl.dim] = pl.velocity;
    double *out = &local[PER_PLANE * p];
    // The spheres near the plane, in order; the others' overlaps are zeroed. Far from the
    // plane: the test below without its square root (sqrt(g*g) is |g| exactly in binary
    // floating point, so this skips exactly the spheres it would). (Its own loop, with the
    // plane's numbers in locals: a store to an overlap could otherwise be one of them.)
    near.clear();
    {
      const int dim = pl.dim, bit = groupbit, col = 3 * p;
      const double *xd = atom->x[0] + dim;    // (x is one block: x[i][dim] is xd[3 i])
      const bool zero = advance;
      for (int i = 0; i < nlocal; i++) {
        if (!(mask[i] & bit)) continue;
        if (fabs(xd[3 * i] - pos) < radius[i]) {
          near.push_back(i);
        } else if (zero) {
          double *u = history[i] + col;
          u[0] = u[1] = u[2] = 0.0;
        }
      }
    }
    for (const int i : near) {
      double *u = &history[i][3 * p];
      const double r = radius[i];
      // rc = centre - contact point (the projection on the plane)
      double rc[3] = {0.0, 0.0, 0.0};
      rc[pl.dim] = x[i][pl.dim] - pos;
      const double rc_len = sqrt(rc[0] * rc[0] + rc[1] * rc[1] + rc[2] * rc[2]);
      // normal overlap; only a sphere whose centre is on the wall's side touches it
      const double overlap = r - rc_len;
      if (!(overlap > 0.0) || !(rc[pl.dim] * pl.sign > 0.0)) {
        if (advance) u[0] = u[1] = u[2] = 0.0;
        continue;
      }
      const double rcn[3] = {rc[0] / rc_len, rc[1] / rc_len, rc[2] / rc_len};
      const double *w = omega[i];
      const double m = rmass[i];

      // normal and tangential relative velocity (no rotating walls)
      double rcn_w[3];
      cross(rcn, w, rcn_w);
      const double rel[3] = {v[i][0] - vwall[0] + rcn_w[0] * r, v[i][1] - vwall[1] + rcn_w[1] * r,
                             v[i][2] - vwall[2] + rcn_w[2] * r};
      const double vn = dot(nvec, rel);
      const double tv[3] = {rel[0] - vn * nvec[0], rel[1] - vn * nvec[1], rel[2] - vn * nvec[2]};

      // radius of the contact area
      const double area_r = sqrt(r * overlap);

      // normal force with damping
      const double kn = 2 * estar * area_r;
      const double fc = 2. / 3. * overlap * kn * fabs(dot(rcn, nvec));
      const double fd = SQRT_5_6_2 * alpha * vn * sqrt(kn * m);
      const double fn = fc + fd;

      // rotate old tangential overlap, calculate new tangential overlap
      double ut[3];
      advance_overlap(u, nvec, tv, dt, ut);

      // tangential force with damping
      const double kt = 8 * gstar * area_r;
      const double fs[3] = {-kt * ut[0], -kt * ut[1], -kt * ut[2]};
      const double ctd = SQRT_5_6_2 * alpha * sqrt(kt * m);
      const double ftd[3] = {tv[0] * ctd, tv[1] * ctd, tv[2] * ctd};

      // check slipping condition and calculate total tangential force
      double ft[3];
      const double fs_len = sqrt(fs[0] * fs[0] + fs[1] * fs[1] + fs[2] * fs[2]);
      const double friction = mu_s * fabs(fn);
      const bool slides = fs_len > friction;
      if (slides) {
        for (int k = 0; k < 3; k++) {
          ft[k] = fs[k] * friction / fs_len;
          ut[k] = ft[k] / -kt;
        }
      } else {
        for (int k = 0; k < 3; k++) ft[k] = fs[k] + ftd[k];
      }

      // rolling torque
      double roll[3] = {0.0, 0.0, 0.0};
      if (mu_r != 0.0) rolling_torque(w, mu_r, fc, r, roll);
      if (cap && mu_r != 0.0) {
        // what the pair style and the planes before this one gave the sphere this step
        double already[3];
        for (int k = 0; k < 3; k++)
          already[k] = ledger[i][ledger::ROLLING + k] + (pair_rows ? pair_rows[i][ledger::ROLLING + k] : 0.0);
        const double scale = ledger::rolling_cap(roll, already, w, m, r, dt);
        for (int k = 0; k < 3; k++) roll[k] *= scale;
      }

      // final forces and moments
      double nft[3];
      cross(nvec, ft, nft);
      const double tot[3] = {nvec[0] * fn + ft[0], nvec[1] * fn + ft[1], nvec[2] * fn + ft[2]};
      const double mom[3] = {nft[0] * -r + roll[0], nft[1] * -r + roll[1], nft[2] * -r + roll[2]};
      for (int k = 0; k < 3; k++) {
        f[i][k] += tot[k];
        torque[i][k] += mom[k];
      }
      out[0] += tot[0];
      out[1] += tot[1];
      out[2] += tot[2];
      out[3] += 1.0;
      const double *us = advance ? ut : u;
      const double spring = 0.5 * kt * dot(us, us);
      local_elastic += (2.0 / 5.0) * fabs(fc) * overlap + spring;
      spring_total += spring;
      if (advance) {
        for (int k = 0; k < 3; k++) u[k] = ut[k];
        if (keep)
          for (int k = 0; k < 3; k++) {
            history[i][last + k] += tot[k];
            history[i][last + 3 + k] += mom[k];
          }
        out[4] += dot(tot, vwall) * dt;    // work of the plane on the sphere
      }
      {
        // the dissipative forces and torques, for their work in the step's kicks; the
        // part F . V dt of it is the moving plane's (musen_ledger.h). A sphere touching
        // two planes is listed twice: its row is settled once, then zero.
        touched.push_back(i);
        double *row = ledger[i];
        const double fdn[3] = {nvec[0] * fd, nvec[1] * fd, nvec[2] * fd};
        ledger::add3(row, ledger::NORMAL, fdn);
        row[ledger::NORMAL_WALL] += dot(fdn, vwall);
        if (!slides) {
          double tdm[3];
          cross(nvec, ftd, tdm);
          ledger::add3(row, ledger::TANGENTIAL, ftd);
          ledger::add3(row, ledger::TANGENTIAL_TORQUE, tdm, -r);
          row[ledger::TANGENTIAL_WALL] += dot(ftd, vwall);
        }
        ledger::add3(row, ledger::ROLLING, roll);
        const double *fspring = slides ? ft : fs;    // the spring's force: capped, or -Kt u_t
        double tsm[3];
        cross(nvec, fspring, tsm);
        ledger::add3(row, ledger::SPRING, fspring);
        ledger::add3(row, ledger::SPRING_TORQUE, tsm, -r);
        row[ledger::SPRING_WALL] += dot(fspring, vwall);
      }
    }
  }
  if (!advance) {
    ledger::clear(ledger, touched.data(), (int) touched.size());
    touched.clear();
  }
  // the springs' energy: this step's, settled in final_integrate; a setup that does not
  // continue the last step starts the account from the energy they store now
  if (advance) spring_now = spring_total;
  else spring_stored = spring_total;
  if (keep) {
    last_step = update->ntimestep;
    last_natoms = atom->natoms;
  }
  total_valid = 0;
}

double FixMusenWall::compute_vector(int n)
{
  if (!total_valid) {
    const int m = PER_PLANE * nplanes;
    std::vector<double> mine(size_vector);
    for (int k = 0; k < m; k++) mine[k] = local[k];
    mine[m] = local_elastic;
    for (int k = 0; k < NSUM; k++) mine[m + 1 + k] = sums[k];
    MPI_Allreduce(mine.data(), total.data(), size_vector, MPI_DOUBLE, MPI_SUM, world);
    total_valid = 1;
  }
  return total[n];
}

double FixMusenWall::compute_scalar()
{
  return compute_vector(PER_PLANE * nplanes);
}

void FixMusenWall::grow_arrays(int nmax)
{
  memory->grow(history, nmax, width, "musen/wall:history");
  memory->grow(ledger, nmax, ledger::WIDTH, "musen/wall:ledger");
  for (int i = nmax_hist; i < nmax; i++)
    for (int k = 0; k < ledger::WIDTH; k++) ledger[i][k] = 0.0;
  for (int i = nmax_hist; i < nmax; i++)
    for (int k = 0; k < width; k++) history[i][k] = 0.0;
  if (nmax > nmax_hist) nmax_hist = nmax;
}

void FixMusenWall::copy_arrays(int i, int j, int /*delflag*/)
{
  memcpy(history[j], history[i], width * sizeof(double));
}

int FixMusenWall::pack_exchange(int i, double *buf)
{
  for (int k = 0; k < width; k++) buf[k] = history[i][k];
  return width;
}

int FixMusenWall::unpack_exchange(int nlocal, double *buf)
{
  for (int k = 0; k < width; k++) history[nlocal][k] = buf[k];
  return width;
}

// Global part: the number of planes, each plane's work so far, the dissipated energies.
void FixMusenWall::write_restart(FILE *fp)
{
  std::vector<double> mine(nplanes + NSUM + 1), all(nplanes + NSUM + 3);
  for (int p = 0; p < nplanes; p++) mine[p] = local[PER_PLANE * p + 4];
  for (int k = 0; k < NSUM; k++) mine[nplanes + k] = sums[k];
  mine[nplanes + NSUM] = spring_stored;
  MPI_Allreduce(mine.data(), all.data(), nplanes + NSUM + 1, MPI_DOUBLE, MPI_SUM, world);
  const double stored = all[nplanes + NSUM];
  all[nplanes + NSUM] = (double) last_step;
  all[nplanes + NSUM + 1] = (double) last_natoms;
  all[nplanes + NSUM + 2] = stored;
  if (comm->me == 0) {
    int size = (4 + nplanes + NSUM) * sizeof(double);
    double n = nplanes;
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(&n, sizeof(double), 1, fp);
    fwrite(all.data(), sizeof(double), nplanes + NSUM + 3, fp);
  }
}

void FixMusenWall::restart(char *buf)
{
  double *data = (double *) buf;
  if (static_cast<int>(data[0]) != nplanes)
    error->all(FLERR, "Fix musen/wall: the restart file has {} planes for fix {}, this command {}",
               static_cast<int>(data[0]), id, nplanes);
  const int me = comm->me;
  for (int p = 0; p < nplanes; p++) local[PER_PLANE * p + 4] = me == 0 ? data[1 + p] : 0.0;
  for (int k = 0; k < NSUM; k++) sums[k] = me == 0 ? data[1 + nplanes + k] : 0.0;
  last_step = (bigint) data[1 + nplanes + NSUM];
  last_natoms = (bigint) data[2 + nplanes + NSUM];
  spring_stored = me == 0 ? data[3 + nplanes + NSUM] : 0.0;
}

int FixMusenWall::pack_restart(int i, double *buf)
{
  buf[0] = width + 1;
  for (int k = 0; k < width; k++) buf[k + 1] = history[i][k];
  return width + 1;
}

void FixMusenWall::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
  m++;
  for (int k = 0; k < width; k++) history[nlocal][k] = extra[nlocal][m++];
}

int FixMusenWall::size_restart(int /*i*/) { return width + 1; }
int FixMusenWall::maxsize_restart() { return width + 1; }

double FixMusenWall::memory_usage()
{
  return (double) nmax_hist * (width + ledger::WIDTH) * sizeof(double);
}
