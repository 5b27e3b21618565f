/* See pair_musen_hertz_mindlin.h and docs/plugin/pair_musen_hertz_mindlin.md.

   CModelPPHertzMindlin::CalculatePP (MUSEN, Models/ParticleParticle/HertzMindlin) step by
   step in LAMMPS's pair loop, MUSEN's names and order of operations kept so that the two
   read side by side: src is the pair's lower atom id, dst the other, the contact vector
   x_dst - x_src (CCollisionsCalculator::CheckPPCollision). */
#include "pair_musen_hertz_mindlin.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_musen_contact_state.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "update.h"

#include "musen_ledger.h"
#include "musen_vector.h"

#include <cmath>
#include <cstring>
#include <vector>

using namespace LAMMPS_NS;

namespace {
const char *STATE_ID = "MUSEN_CONTACT_STATE";
}    // namespace
using namespace musen;

PairMusenHertzMindlin::PairMusenHertzMindlin(LAMMPS *lmp) :
    Pair(lmp), estar(nullptr), gstar(nullptr), restitution(nullptr), alpha(nullptr), mu_s(nullptr), mu_r(nullptr),
    maxrad(nullptr), cap(0), id_state(nullptr), state(nullptr)
{
  single_enable = 0;          // a contact's force depends on its history
  restartinfo = 1;
  writedata = 1;
  finitecutflag = 1;          // the cutoff follows the spheres' sizes
  no_virial_fdotr_compute = 1;
  centroidstressflag = CENTROID_NOTAVAIL;
  // the energy dissipated so far [J]: normal damping, tangential damping, sliding, rolling
  nextra = FixMusenContactState::NSUM;
  pvector = new double[nextra];
  for (int k = 0; k < nextra; k++) pvector[k] = 0.0;
  id_state = utils::strdup(STATE_ID);
}

PairMusenHertzMindlin::~PairMusenHertzMindlin()
{
  if (id_state && modify->get_fix_by_id(id_state)) modify->delete_fix(id_state);
  delete[] id_state;
  delete[] pvector;
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(estar);
    memory->destroy(gstar);
    memory->destroy(restitution);
    memory->destroy(alpha);
    memory->destroy(mu_s);
    memory->destroy(mu_r);
    delete[] maxrad;
  }
}

void PairMusenHertzMindlin::allocate()
{
  allocated = 1;
  const int n = atom->ntypes;
  memory->create(setflag, n + 1, n + 1, "pair:setflag");
  for (int i = 1; i <= n; i++)
    for (int j = i; j <= n; j++) setflag[i][j] = 0;
  memory->create(cutsq, n + 1, n + 1, "pair:cutsq");
  memory->create(estar, n + 1, n + 1, "pair:estar");
  memory->create(gstar, n + 1, n + 1, "pair:gstar");
  memory->create(restitution, n + 1, n + 1, "pair:restitution");
  memory->create(alpha, n + 1, n + 1, "pair:alpha");
  memory->create(mu_s, n + 1, n + 1, "pair:mu_s");
  memory->create(mu_r, n + 1, n + 1, "pair:mu_r");
  maxrad = new double[n + 1];
}

void PairMusenHertzMindlin::settings(int narg, char **arg)
{
  cap = 0;
  int iarg = 0;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "rolling_cap") == 0) {
      if (iarg + 2 > narg) error->all(FLERR, "Illegal pair_style musen/hertz-mindlin command: rolling_cap needs yes or no");
      cap = utils::logical(FLERR, arg[iarg + 1], false, lmp);
      iarg += 2;
    } else {
      error->all(FLERR, "Illegal pair_style musen/hertz-mindlin keyword: {} (pair_style musen/hertz-mindlin "
                        "[rolling_cap yes|no])", arg[iarg]);
    }
  }
}

void PairMusenHertzMindlin::coeff(int narg, char **arg)
{
  if (narg != 7)
    error->all(FLERR, "Incorrect args for pair coefficients: pair_coeff I J E* G* e mu_s mu_r (musen/hertz-mindlin)");
  if (!allocated) allocate();
  int ilo, ihi, jlo, jhi;
  utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
  utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);
  const double e_star = utils::numeric(FLERR, arg[2], false, lmp);
  const double g_star = utils::numeric(FLERR, arg[3], false, lmp);
  const double e = utils::numeric(FLERR, arg[4], false, lmp);
  const double mus = utils::numeric(FLERR, arg[5], false, lmp);
  const double mur = utils::numeric(FLERR, arg[6], false, lmp);
  if (!(e_star > 0.0)) error->all(FLERR, "Illegal pair_coeff for musen/hertz-mindlin: E* must be > 0, got {}", arg[2]);
  if (!(g_star > 0.0)) error->all(FLERR, "Illegal pair_coeff for musen/hertz-mindlin: G* must be > 0, got {}", arg[3]);
  if (!(e > 0.0 && e <= 1.0))
    error->all(FLERR, "Illegal pair_coeff for musen/hertz-mindlin: the restitution coefficient e must be in (0, 1], "
                      "got {}", arg[4]);
  if (!(mus >= 0.0)) error->all(FLERR, "Illegal pair_coeff for musen/hertz-mindlin: mu_s must be >= 0, got {}", arg[5]);
  if (!(mur >= 0.0)) error->all(FLERR, "Illegal pair_coeff for musen/hertz-mindlin: mu_r must be >= 0, got {}", arg[6]);
  int count = 0;
  for (int i = ilo; i <= ihi; i++) {
    for (int j = jlo > i ? jlo : i; j <= jhi; j++) {
      estar[i][j] = e_star;
      gstar[i][j] = g_star;
      restitution[i][j] = e;
      alpha[i][j] = alpha_of(e);
      mu_s[i][j] = mus;
      mu_r[i][j] = mur;
      setflag[i][j] = 1;
      count++;
    }
  }
  if (count == 0) error->all(FLERR, "Incorrect args for pair coefficients");
  if (state) state->last_step = -1;    // new coefficients: the last step's forces are not theirs
}

void PairMusenHertzMindlin::create_state()
{
  if (!modify->get_fix_by_id(id_state)) modify->add_fix(std::string(id_state) + " all MUSEN/CONTACT/STATE");
  auto fix = modify->get_fix_by_id(id_state);
  state = fix ? dynamic_cast<FixMusenContactState *>(fix) : nullptr;
  if (!state) error->all(FLERR, "Pair style musen/hertz-mindlin lost its contact history fix {}", id_state);
}

void PairMusenHertzMindlin::init_style()
{
  if (!atom->radius_flag || !atom->rmass_flag || !atom->omega_flag || !atom->torque_flag)
    error->all(FLERR, "Pair style musen/hertz-mindlin needs atoms with radius, mass, omega and torque "
                      "(atom_style sphere or bpm/sphere)");
  if (!comm->ghost_velocity) error->all(FLERR, "Pair style musen/hertz-mindlin needs ghost velocities: comm_modify vel yes");
  if (force->pair != this)
    error->all(FLERR, "Pair style musen/hertz-mindlin cannot be a sub-style of pair_style hybrid: its contact "
                      "history follows the whole neighbour list");
  if (update->whichflag == 2)
    error->all(FLERR, "Pair style musen/hertz-mindlin cannot be minimized: its tangential force depends on the "
                      "path (history), not only on the positions; use run");
  const int ghosts = comm->nprocs > 1 || domain->xperiodic || domain->yperiodic || domain->zperiodic;
  if (force->newton_pair && ghosts)
    error->all(FLERR, "Pair style musen/hertz-mindlin needs newton_pair off with more than one rank or periodic "
                      "boundaries (each rank then keeps the history of its own spheres' contacts): newton off off");

  // the largest radius of each type (the neighbour list's cutoff is the sum of two radii)
  const int ntypes = atom->ntypes;
  double *local = new double[ntypes + 1];
  for (int t = 0; t <= ntypes; t++) local[t] = 0.0;
  double *radius = atom->radius;
  int *type = atom->type;
  for (int i = 0; i < atom->nlocal; i++)
    if (radius[i] > local[type[i]]) local[type[i]] = radius[i];
  MPI_Allreduce(local, maxrad, ntypes + 1, MPI_DOUBLE, MPI_MAX, world);
  delete[] local;

  neighbor->add_request(this, NeighConst::REQ_SIZE);
  create_state();
}

void PairMusenHertzMindlin::init_list(int /*id*/, NeighList *ptr)
{
  list = ptr;
  if (state) state->list = ptr;
}

double PairMusenHertzMindlin::init_one(int i, int j)
{
  if (setflag[i][j] == 0)
    error->all(FLERR, "Pair style musen/hertz-mindlin: no pair_coeff for types {} {} (MUSEN's interaction "
                      "properties belong to a pair of materials: there is no mixing rule)", i, j);
  estar[j][i] = estar[i][j];
  gstar[j][i] = gstar[i][j];
  restitution[j][i] = restitution[i][j];
  alpha[j][i] = alpha[i][j];
  mu_s[j][i] = mu_s[i][j];
  mu_r[j][i] = mu_r[i][j];
  double cut = maxrad[i] + maxrad[j];
  if (cut <= 0.0) cut = 2.0 * (maxrad[i] > maxrad[j] ? maxrad[i] : maxrad[j]);
  if (cut <= 0.0) cut = neighbor->skin;    // a type without atoms
  return cut;
}

// Forces and torques of this step on the owned atoms (complete: no ghost atoms with
// newton_pair on, each rank's own pairs with it off), kept with the atoms for a setup at
// the same step.
void PairMusenHertzMindlin::save_last(double **before_f, double **before_t)
{
  const int nlocal = atom->nlocal;
  double **f = atom->f, **torque = atom->torque, **last = state->lastft;
  for (int i = 0; i < nlocal; i++) {
    for (int k = 0; k < 3; k++) {
      last[i][k] = before_f ? f[i][k] - before_f[i][k] : f[i][k];
      last[i][3 + k] = before_t ? torque[i][k] - before_t[i][k] : torque[i][k];
    }
  }
  state->last_step = update->ntimestep;
  state->last_natoms = atom->natoms;
}

// A setup at the step of the last forces, with the same atoms: those forces again.
bool PairMusenHertzMindlin::can_replay() const
{
  return update->ntimestep == state->last_step && atom->natoms == state->last_natoms;
}

void PairMusenHertzMindlin::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);
  const int setup = update->setupflag;
  const int advance = !setup;    // a setup uses the history as it is (MUSEN has no setup)

  double **x = atom->x, **v = atom->v, **f = atom->f, **omega = atom->omega, **torque = atom->torque;
  double *radius = atom->radius, *rmass = atom->rmass;
  int *type = atom->type;
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int newton_pair = force->newton_pair;
  const double dt = update->dt;

  // In a setup: the kernel runs for the energies and the virial, and the forces of the
  // last step replace its own where they exist (see can_replay). In a step: the forces start
  // from zero when nothing acts before the pair (then no copy of them is needed).
  double **before_f = nullptr, **before_t = nullptr;
  const int nsave = force->newton ? nlocal + atom->nghost : nlocal;
  const bool clean = modify->n_pre_force == 0;
  if (setup || !clean) {
    memory->create(before_f, nsave > 0 ? nsave : 1, 3, "pair:before_f");
    memory->create(before_t, nsave > 0 ? nsave : 1, 3, "pair:before_t");
    for (int i = 0; i < nsave; i++)
      for (int k = 0; k < 3; k++) {
        before_f[i][k] = f[i][k];
        before_t[i][k] = torque[i][k];
      }
  }

  // this step's dissipative forces and torques of the owned atoms (musen_ledger.h)
  double **ledger = state->ledger;
  double spring = 0.0;    // this rank's share of the tangential springs' energy [J]
  // (zero between steps: the state fix clears what it settles; a setup fills it too, for
  // the rolling cap, and clears it after)
  std::vector<int> &rows = state->ledger_rows;
  rows.clear();
  if (advance) state->ledger_step = update->ntimestep;

  double *u_all = state->pairstore;
  int *first = state->first;
  double *sums = state->sums;
  const int inum = list->inum;
  int *ilist = list->ilist;
  int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;

  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const double xi0 = x[i][0], xi1 = x[i][1], xi2 = x[i][2], ri = radius[i];
    const int itype = type[i];
    int *jlist = firstneigh[i];
    const int jnum = numneigh[i];
    double *u_i = u_all + (long) FixMusenContactState::NVALUE * first[i];
    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const double d0 = x[j][0] - xi0, d1 = x[j][1] - xi1, d2 = x[j][2] - xi2;
      const double radsum = ri + radius[j];
      double *u = u_i + FixMusenContactState::NVALUE * jj;
      if (!((radsum * radsum) > d0 * d0 + d1 * d1 + d2 * d2)) {
        // not touching: MUSEN removes the collision, the next contact starts from zero
        if (advance) u[0] = u[1] = u[2] = 0.0;
        continue;
      }
      const int jtype = type[j];
      // MUSEN's src and dst
      const int s = tag[i] < tag[j] ? i : j;
      const int d = s == i ? j : i;
      const double r1 = radius[s], r2 = radius[d];
      const double cv[3] = {x[d][0] - x[s][0], x[d][1] - x[s][1], x[d][2] - x[s][2]};    // vContactVector
      const double squared = cv[0] * cv[0] + cv[1] * cv[1] + cv[2] * cv[2];
      const double overlap = r1 + r2 - sqrt(squared);    // dNormalOverlap
      const double req = r1 * r2 / (r1 + r2);             // dEquivRadius
      const double meq = rmass[s] * rmass[d] / (rmass[s] + rmass[d]);    // dEquivMass
      const double *w1 = omega[s], *w2 = omega[d];

      const double c1 = r1 / (r1 + r2), c2 = -r2 / (r1 + r2);
      const double rc1[3] = {cv[0] * c1, cv[1] * c1, cv[2] * c1};
      const double rc2[3] = {cv[0] * c2, cv[1] * c2, cv[2] * c2};
      const double len = sqrt(cv[0] * cv[0] + cv[1] * cv[1] + cv[2] * cv[2]);
      const double n[3] = {cv[0] / len, cv[1] / len, cv[2] / len};    // Normalized()

      // normal and tangential relative velocity
      double w2rc2[3], w1rc1[3];
      cross(w2, rc2, w2rc2);
      cross(w1, rc1, w1rc1);
      const double rel[3] = {(v[d][0] + w2rc2[0]) - (v[s][0] + w1rc1[0]), (v[d][1] + w2rc2[1]) - (v[s][1] + w1rc1[1]),
                             (v[d][2] + w2rc2[2]) - (v[s][2] + w1rc1[2])};
      const double vn = dot(n, rel);
      const double tv[3] = {rel[0] - vn * n[0], rel[1] - vn * n[1], rel[2] - vn * n[2]};

      // radius of the contact area
      const double area_r = sqrt(req * overlap);

      // normal force with damping
      const double a = alpha[itype][jtype];
      const double kn = 2 * estar[itype][jtype] * area_r;
      const double fc = -overlap * kn * 2. / 3.;
      const double fd = -SQRT_5_6_2 * a * vn * sqrt(kn * meq);
      const double fn = fc + fd;

      // rotate old tangential overlap, calculate new tangential overlap
      double ut[3];
      advance_overlap(u, n, tv, dt, ut);

      // tangential force with damping
      const double kt = 8 * gstar[itype][jtype] * area_r;
      const double fs[3] = {ut[0] * kt, ut[1] * kt, ut[2] * kt};
      const double ctd = -SQRT_5_6_2 * a * sqrt(kt * meq);
      const double ftd[3] = {tv[0] * ctd, tv[1] * ctd, tv[2] * ctd};

      // check slipping condition and calculate total tangential force
      double ft[3];
      const double fs_len = sqrt(fs[0] * fs[0] + fs[1] * fs[1] + fs[2] * fs[2]);
      const double friction = mu_s[itype][jtype] * fabs(fn);
      const bool slides = fs_len > friction;
      if (slides) {
        for (int k = 0; k < 3; k++) {
          ft[k] = fs[k] * friction / fs_len;
          ut[k] = ft[k] / kt;
        }
      } else {
        for (int k = 0; k < 3; k++) ft[k] = fs[k] + ftd[k];
      }

      // rolling torque
      const double mur = mu_r[itype][jtype];
      double roll1[3] = {0.0, 0.0, 0.0}, roll2[3] = {0.0, 0.0, 0.0};
      if (mur != 0.0) {
        rolling_torque(w1, mur, fc, r1, roll1);
        rolling_torque(w2, mur, fc, r2, roll2);
      }

      // final forces and moments
      double nft[3];
      cross(n, ft, nft);
      const double total[3] = {n[0] * fn + ft[0], n[1] * fn + ft[1], n[2] * fn + ft[2]};
      // a ghost sphere gets its share only with newton_pair on (then it goes to its owner);
      // with it off its own rank computes the pair for it (force->newton may still be on for
      // the bonds, and would send a ghost's force home again)
      if (newton_pair || s < nlocal) {
        f[s][0] += total[0];
        f[s][1] += total[1];
        f[s][2] += total[2];
        torque[s][0] += nft[0] * r1 + (cap ? 0.0 : roll1[0]);
        torque[s][1] += nft[1] * r1 + (cap ? 0.0 : roll1[1]);
        torque[s][2] += nft[2] * r1 + (cap ? 0.0 : roll1[2]);
      }
      if (newton_pair || d < nlocal) {
        f[d][0] -= total[0];
        f[d][1] -= total[1];
        f[d][2] -= total[2];
        torque[d][0] += nft[0] * r2 + (cap ? 0.0 : roll2[0]);
        torque[d][1] += nft[1] * r2 + (cap ? 0.0 : roll2[1]);
        torque[d][2] += nft[2] * r2 + (cap ? 0.0 : roll2[2]);
      }

      if (advance) {
        u[0] = ut[0];
        u[1] = ut[1];
        u[2] = ut[2];
      }
      {
        // the dissipative forces and torques on the owned spheres, for their work in the
        // step's kicks (musen_ledger.h; owned spheres only: where there are ghosts,
        // newton_pair is off and each rank has its own spheres' pairs)
        double tdm[3] = {0.0, 0.0, 0.0};
        if (!slides) cross(n, ftd, tdm);
        const double fdn[3] = {n[0] * fd, n[1] * fd, n[2] * fd};
        const double *fspring = slides ? ft : fs;    // the spring's force: capped, or Kt u_t
        double tsm[3];
        cross(n, fspring, tsm);
        if (s < nlocal) {
          rows.push_back(s);
          double *row = ledger[s];
          ledger::add3(row, ledger::NORMAL, fdn);
          if (!slides) {
            ledger::add3(row, ledger::TANGENTIAL, ftd);
            ledger::add3(row, ledger::TANGENTIAL_TORQUE, tdm, r1);
          }
          ledger::add3(row, ledger::ROLLING, roll1);
          ledger::add3(row, ledger::SPRING, fspring);
          ledger::add3(row, ledger::SPRING_TORQUE, tsm, r1);
        }
        if (d < nlocal) {
          rows.push_back(d);
          double *row = ledger[d];
          ledger::add3(row, ledger::NORMAL, fdn, -1.0);
          if (!slides) {
            ledger::add3(row, ledger::TANGENTIAL, ftd, -1.0);
            ledger::add3(row, ledger::TANGENTIAL_TORQUE, tdm, r2);
          }
          ledger::add3(row, ledger::ROLLING, roll2);
          ledger::add3(row, ledger::SPRING, fspring, -1.0);
          ledger::add3(row, ledger::SPRING_TORQUE, tsm, r2);
        }
      }
      // the spring's stored energy (a pair with a ghost is computed by both ranks with
      // newton_pair off: half each)
      {
        const double *us = advance ? ut : u;
        spring += ((newton_pair || j < nlocal) ? 0.5 : 0.25) * kt * dot(us, us);
      }
      if (evflag) {
        // the elastic energy of the contact as it is stored: Hertz's (2/5) F delta and
        // the tangential spring's (1/2) kt |u_t|^2
        const double *us = advance ? ut : u;
        const double evdwl = eflag ? (2.0 / 5.0) * fabs(fc) * overlap + 0.5 * kt * dot(us, us) : 0.0;
        const double sign = s == i ? 1.0 : -1.0;    // force on i
        ev_tally_xyz(i, j, nlocal, newton_pair, evdwl, 0.0, sign * total[0], sign * total[1], sign * total[2],
                     -d0, -d1, -d2);
      }
    }
  }

  // rolling_cap: each sphere's rolling torque of this step, scaled to stop its spin at most
  if (cap) {
    const double none[3] = {0.0, 0.0, 0.0};
    for (int i = 0; i < nlocal; i++) {    // (rows lists a sphere once per contact)
      double *roll = ledger[i] + ledger::ROLLING;
      const double scale = ledger::rolling_cap(roll, none, omega[i], rmass[i], radius[i], dt);
      for (int k = 0; k < 3; k++) {
        roll[k] *= scale;
        torque[i][k] += roll[k];
      }
    }
  }

  if (!advance) {
    ledger::clear(ledger, rows.data(), (int) rows.size());
    rows.clear();
  }

  // the springs' energy: this step's, settled by the state fix; a setup that does not
  // continue the last step starts the account from the energy they store now
  if (advance) state->spring_now = spring;
  else if (!can_replay()) state->spring_stored = spring;

  if (setup && can_replay()) {
    // the setup's own forces give way to those of the last step (owned atoms: a ghost's
    // share is its owner's)
    double **last = state->lastft;
    for (int i = 0; i < nsave; i++)
      for (int k = 0; k < 3; k++) {
        f[i][k] = before_f[i][k] + (i < nlocal ? last[i][k] : 0.0);
        torque[i][k] = before_t[i][k] + (i < nlocal ? last[i][3 + k] : 0.0);
      }
  }
  if (!setup) save_last(clean ? nullptr : before_f, clean ? nullptr : before_t);
  for (int k = 0; k < nextra; k++) pvector[k] = sums[k];
  memory->destroy(before_f);
  memory->destroy(before_t);
}

// Restart: the coefficients (E*, G*, e, mu_s, mu_r of each type pair); the contact history
// and the dissipated energies are the state fix's.
void PairMusenHertzMindlin::write_restart(FILE *fp)
{
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) {
      fwrite(&setflag[i][j], sizeof(int), 1, fp);
      if (setflag[i][j]) {
        const double c[5] = {estar[i][j], gstar[i][j], restitution[i][j], mu_s[i][j], mu_r[i][j]};
        fwrite(c, sizeof(double), 5, fp);
      }
    }
}

void PairMusenHertzMindlin::read_restart(FILE *fp)
{
  allocate();
  const int me = comm->me;
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) {
      if (me == 0) utils::sfread(FLERR, &setflag[i][j], sizeof(int), 1, fp, nullptr, error);
      MPI_Bcast(&setflag[i][j], 1, MPI_INT, 0, world);
      if (setflag[i][j]) {
        double c[5];
        if (me == 0) utils::sfread(FLERR, c, sizeof(double), 5, fp, nullptr, error);
        MPI_Bcast(c, 5, MPI_DOUBLE, 0, world);
        estar[i][j] = c[0];
        gstar[i][j] = c[1];
        restitution[i][j] = c[2];
        alpha[i][j] = alpha_of(c[2]);
        mu_s[i][j] = c[3];
        mu_r[i][j] = c[4];
      }
    }
}

// Restart: the style's settings (rolling_cap)
void PairMusenHertzMindlin::write_restart_settings(FILE *fp)
{
  fwrite(&cap, sizeof(int), 1, fp);
}

void PairMusenHertzMindlin::read_restart_settings(FILE *fp)
{
  if (comm->me == 0) utils::sfread(FLERR, &cap, sizeof(int), 1, fp, nullptr, error);
  MPI_Bcast(&cap, 1, MPI_INT, 0, world);
}

namespace {
// write_data, with `pair ii` (the default) and `pair ij` alike
void warn_history_lost(Error *error)
{
  error->warning(FLERR, "write_data keeps the musen/hertz-mindlin coefficients but not the contacts' tangential "
                        "overlaps (a data file has no place for them): a run from it starts every contact afresh; "
                        "write_restart keeps them");
}
}    // namespace

void PairMusenHertzMindlin::write_data(FILE *fp)
{
  warn_history_lost(error);
  for (int i = 1; i <= atom->ntypes; i++)
    fprintf(fp, "%d %.17g %.17g %.17g %.17g %.17g\n", i, estar[i][i], gstar[i][i], restitution[i][i], mu_s[i][i],
            mu_r[i][i]);
}

void PairMusenHertzMindlin::write_data_all(FILE *fp)
{
  warn_history_lost(error);
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++)
      fprintf(fp, "%d %d %.17g %.17g %.17g %.17g %.17g\n", i, j, estar[i][j], gstar[i][j], restitution[i][j],
              mu_s[i][j], mu_r[i][j]);
}

double PairMusenHertzMindlin::memory_usage()
{
  return 0.0;    // the history and the last forces are the state fix's
}
