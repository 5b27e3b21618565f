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
#include "musen_simd.h"
#include "musen_vector.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <vector>

using namespace LAMMPS_NS;

namespace {
const char *STATE_ID = "MUSEN_CONTACT_STATE";
}    // namespace
using namespace musen;

namespace LAMMPS_NS {
// One batch of touching pairs in columns (structure of arrays): what the contact kernel
// reads and writes. s is MUSEN's src sphere (the lower atom id), d its dst.
struct ContactBatch {
  static constexpr int SIZE = 32;
  int s[SIZE], d[SIZE], i[SIZE], j[SIZE];    // the spheres; i, j: the list's pair
  double *u[SIZE];                           // the pair's carried tangential overlap
  alignas(64) double cv[3][SIZE];            // x_d - x_s [m]
  alignas(64) double dij[3][SIZE];           // x_j - x_i [m] (the virial's)
  alignas(64) double vs[3][SIZE], vd[3][SIZE], ws[3][SIZE], wd[3][SIZE];
  alignas(64) double r1[SIZE], r2[SIZE], ms[SIZE], md[SIZE];
  alignas(64) double uold[3][SIZE];
  alignas(64) double estar[SIZE], gstar[SIZE], alpha[SIZE], mus[SIZE], mur[SIZE];
  // out
  alignas(64) double total[3][SIZE];     // force on s [N]
  alignas(64) double nft[3][SIZE];       // n x F_t [N]
  alignas(64) double roll1[3][SIZE], roll2[3][SIZE];    // rolling torques on s and d [N m]
  alignas(64) double ut[3][SIZE];        // the new tangential overlap [m]
  alignas(64) double fdn[3][SIZE], ftd[3][SIZE], tdm[3][SIZE], fspring[3][SIZE], tsm[3][SIZE];
  alignas(64) double fc[SIZE], overlap[SIZE], kt[SIZE];
  // (64-bit, as wide as the doubles: with a 32-bit column GCC computes eight pairs an
  // iteration, two registers a value, and spills)
  int64_t slides[SIZE];
};
}    // namespace LAMMPS_NS

namespace {
// The near list's margin, of the neighbour skin, and how close to half of it a sphere may
// move before the list is made again (NEAR_SAFE: the square of 0.99).
constexpr double NEAR_MARGIN = 0.2;
constexpr double NEAR_SAFE = 0.99 * 0.99;

// column b of `out` = a x c (MUSEN's a * b of two vectors, musen::cross)
inline __attribute__((always_inline, MUSEN_SELECTS)) void cross_into(double (&out)[3][ContactBatch::SIZE], const int b,
                                                      const double a0, const double a1, const double a2,
                                                      const double c0, const double c1, const double c2)
{
  out[0][b] = a1 * c2 - a2 * c1;
  out[1][b] = a2 * c0 - a0 * c2;
  out[2][b] = a0 * c1 - a1 * c0;
}

// CModelPPHertzMindlin::CalculatePP for each pair of the batch, every operation in the
// order of the scalar code (advance_overlap, rolling_torque in musen_vector.h), its
// branches as selects, so that the compiler computes several pairs at once and each gets
// the bits of the plain loop (no FMA, which would round differently; MUSEN_SELECTS:
// musen_simd.h).
inline __attribute__((always_inline, MUSEN_SELECTS)) void contact_body(ContactBatch &B, const int nb, const double dt)
{
#pragma GCC ivdep
  for (int b = 0; b < nb; b++) {
    const double r1 = B.r1[b], r2 = B.r2[b];
    const double cv0 = B.cv[0][b], cv1 = B.cv[1][b], cv2 = B.cv[2][b];
    const double squared = cv0 * cv0 + cv1 * cv1 + cv2 * cv2;
    const double len = sqrt(squared);
    const double overlap = r1 + r2 - len;    // dNormalOverlap
    const double req = r1 * r2 / (r1 + r2);    // dEquivRadius
    const double meq = B.ms[b] * B.md[b] / (B.ms[b] + B.md[b]);    // dEquivMass
    const double c1 = r1 / (r1 + r2), c2 = -r2 / (r1 + r2);
    const double rc10 = cv0 * c1, rc11 = cv1 * c1, rc12 = cv2 * c1;
    const double rc20 = cv0 * c2, rc21 = cv1 * c2, rc22 = cv2 * c2;
    const double n0 = cv0 / len, n1 = cv1 / len, n2 = cv2 / len;    // Normalized()
    const double w10 = B.ws[0][b], w11 = B.ws[1][b], w12 = B.ws[2][b];
    const double w20 = B.wd[0][b], w21 = B.wd[1][b], w22 = B.wd[2][b];
    // normal and tangential relative velocity: (v_d + w_d x rc2) - (v_s + w_s x rc1)
    const double a0 = w21 * rc22 - w22 * rc21, a1 = w22 * rc20 - w20 * rc22, a2 = w20 * rc21 - w21 * rc20;
    const double b0 = w11 * rc12 - w12 * rc11, b1 = w12 * rc10 - w10 * rc12, b2 = w10 * rc11 - w11 * rc10;
    const double rel0 = (B.vd[0][b] + a0) - (B.vs[0][b] + b0);
    const double rel1 = (B.vd[1][b] + a1) - (B.vs[1][b] + b1);
    const double rel2 = (B.vd[2][b] + a2) - (B.vs[2][b] + b2);
    const double vn = n0 * rel0 + n1 * rel1 + n2 * rel2;
    const double tv0 = rel0 - vn * n0, tv1 = rel1 - vn * n1, tv2 = rel2 - vn * n2;

    // radius of the contact area
    const double area_r = sqrt(req * overlap);

    // normal force with damping
    const double a = B.alpha[b];
    const double kn = 2 * B.estar[b] * area_r;
    const double fc = -overlap * kn * 2. / 3.;
    const double fd = -musen::SQRT_5_6_2 * a * vn * sqrt(kn * meq);
    const double fn = fc + fd;

    // rotate old tangential overlap, calculate new tangential overlap (advance_overlap)
    const double u0 = B.uold[0][b], u1 = B.uold[1][b], u2 = B.uold[2][b];
    const double nu = n0 * u0 + n1 * u1 + n2 * u2;
    double rot0 = u0 - n0 * nu, rot1 = u1 - n1 * nu, rot2 = u2 - n2 * nu;
    const int rot_significant = (fabs(rot0) > musen::MIN_SIGNIFICANT) | (fabs(rot1) > musen::MIN_SIGNIFICANT) |
        (fabs(rot2) > musen::MIN_SIGNIFICANT);
    const double rscale = sqrt(u0 * u0 + u1 * u1 + u2 * u2) / sqrt(rot0 * rot0 + rot1 * rot1 + rot2 * rot2);
    // (both sides computed, then chosen: a select, not a branch)
    const double rs0 = rot0 * rscale, rs1 = rot1 * rscale, rs2 = rot2 * rscale;
    rot0 = rot_significant ? rs0 : rot0;
    rot1 = rot_significant ? rs1 : rot1;
    rot2 = rot_significant ? rs2 : rot2;
    double ut0 = rot0 + tv0 * dt, ut1 = rot1 + tv1 * dt, ut2 = rot2 + tv2 * dt;

    // tangential force with damping
    const double kt = 8 * B.gstar[b] * area_r;
    const double fs0 = ut0 * kt, fs1 = ut1 * kt, fs2 = ut2 * kt;
    const double ctd = -musen::SQRT_5_6_2 * a * sqrt(kt * meq);
    const double ftd0 = tv0 * ctd, ftd1 = tv1 * ctd, ftd2 = tv2 * ctd;

    // check slipping condition and calculate total tangential force
    const double fs_len = sqrt(fs0 * fs0 + fs1 * fs1 + fs2 * fs2);
    const double friction = B.mus[b] * fabs(fn);
    const int64_t slides = fs_len > friction;
    const double fslide0 = fs0 * friction / fs_len, fslide1 = fs1 * friction / fs_len,
                 fslide2 = fs2 * friction / fs_len;
    const double fstick0 = fs0 + ftd0, fstick1 = fs1 + ftd1, fstick2 = fs2 + ftd2;
    const double uslide0 = fslide0 / kt, uslide1 = fslide1 / kt, uslide2 = fslide2 / kt;
    const double ft0 = slides ? fslide0 : fstick0;
    const double ft1 = slides ? fslide1 : fstick1;
    const double ft2 = slides ? fslide2 : fstick2;
    ut0 = slides ? uslide0 : ut0;
    ut1 = slides ? uslide1 : ut1;
    ut2 = slides ? uslide2 : ut2;

    // rolling torque (rolling_torque; none where mu_r is 0 or the spin not significant)
    const double mur = B.mur[b];
    const int sig1 = (fabs(w10) > musen::MIN_SIGNIFICANT) | (fabs(w11) > musen::MIN_SIGNIFICANT) |
        (fabs(w12) > musen::MIN_SIGNIFICANT);
    const int sig2 = (fabs(w20) > musen::MIN_SIGNIFICANT) | (fabs(w21) > musen::MIN_SIGNIFICANT) |
        (fabs(w22) > musen::MIN_SIGNIFICANT);
    const int roll_on = mur != 0.0;
    const double scale1 = -mur * fabs(fc) * r1 / sqrt(w10 * w10 + w11 * w11 + w12 * w12);
    const double scale2 = -mur * fabs(fc) * r2 / sqrt(w20 * w20 + w21 * w21 + w22 * w22);
    const int on1 = roll_on & sig1, on2 = roll_on & sig2;
    const double q10 = w10 * scale1, q11 = w11 * scale1, q12 = w12 * scale1;
    const double q20 = w20 * scale2, q21 = w21 * scale2, q22 = w22 * scale2;
    B.roll1[0][b] = on1 ? q10 : 0.0;
    B.roll1[1][b] = on1 ? q11 : 0.0;
    B.roll1[2][b] = on1 ? q12 : 0.0;
    B.roll2[0][b] = on2 ? q20 : 0.0;
    B.roll2[1][b] = on2 ? q21 : 0.0;
    B.roll2[2][b] = on2 ? q22 : 0.0;

    // final forces and moments
    cross_into(B.nft, b, n0, n1, n2, ft0, ft1, ft2);
    B.total[0][b] = n0 * fn + ft0;
    B.total[1][b] = n1 * fn + ft1;
    B.total[2][b] = n2 * fn + ft2;
    B.ut[0][b] = ut0;
    B.ut[1][b] = ut1;
    B.ut[2][b] = ut2;

    // for the ledger: the dissipative forces, their moments, the spring's force
    B.fdn[0][b] = n0 * fd;
    B.fdn[1][b] = n1 * fd;
    B.fdn[2][b] = n2 * fd;
    B.ftd[0][b] = ftd0;
    B.ftd[1][b] = ftd1;
    B.ftd[2][b] = ftd2;
    cross_into(B.tdm, b, n0, n1, n2, ftd0, ftd1, ftd2);
    const double sp0 = slides ? ft0 : fs0, sp1 = slides ? ft1 : fs1, sp2 = slides ? ft2 : fs2;
    B.fspring[0][b] = sp0;
    B.fspring[1][b] = sp1;
    B.fspring[2][b] = sp2;
    cross_into(B.tsm, b, n0, n1, n2, sp0, sp1, sp2);
    B.fc[b] = fc;
    B.overlap[b] = overlap;
    B.kt[b] = kt;
    B.slides[b] = slides;
  }
}

// The same code twice: for processors with AVX2 (4 pairs at once) and without (SSE2, 2).
#ifdef MUSEN_HAVE_AVX2
__attribute__((target("avx2"), MUSEN_SELECTS)) void contact_batch_avx2(ContactBatch &B, const int nb, const double dt)
{
  contact_body(B, nb, dt);
}
#endif

__attribute__((MUSEN_SELECTS)) void contact_batch_plain(ContactBatch &B, const int nb, const double dt)
{
  contact_body(B, nb, dt);
}

void contact_batch(ContactBatch &B, const int nb, const double dt)
{
#ifdef MUSEN_HAVE_AVX2
  const bool avx2 = musen::use_avx2();
  if (avx2) {
    contact_batch_avx2(B, nb, dt);
    return;
  }
#endif
  contact_batch_plain(B, nb, dt);
}
}    // namespace

PairMusenHertzMindlin::PairMusenHertzMindlin(LAMMPS *lmp) :
    Pair(lmp), estar(nullptr), gstar(nullptr), restitution(nullptr), alpha(nullptr), mu_s(nullptr), mu_r(nullptr),
    maxrad(nullptr), cap(0), id_state(nullptr), state(nullptr), batch(new ContactBatch)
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
  delete batch;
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
  state->ledger_forget();
  if (advance) state->ledger_step = update->ntimestep;

  double *u_all = state->pairstore;
  double *sums = state->sums;

  // The touching pairs go in batches to the contact kernel (contact_batch, in columns),
  // and its results to the spheres in the order of the list, as a plain loop would.
  ContactBatch &B = *batch;
  int nb = 0;
  auto flush = [&]() {
    contact_batch(B, nb, dt);
    for (int b = 0; b < nb; b++) {
      const int s = B.s[b], d = B.d[b], i = B.i[b], j = B.j[b];
      const double r1 = B.r1[b], r2 = B.r2[b];
      const double total[3] = {B.total[0][b], B.total[1][b], B.total[2][b]};
      const double nft[3] = {B.nft[0][b], B.nft[1][b], B.nft[2][b]};
      const double roll1[3] = {B.roll1[0][b], B.roll1[1][b], B.roll1[2][b]};
      const double roll2[3] = {B.roll2[0][b], B.roll2[1][b], B.roll2[2][b]};
      // a ghost sphere gets its share only with newton_pair on (then it goes to its owner);
      // with it off its own rank computes the pair for it (force->newton may still be on
      // for the bonds, and would send a ghost's force home again)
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
      const double ut[3] = {B.ut[0][b], B.ut[1][b], B.ut[2][b]};
      if (advance) {
        double *u = B.u[b];
        u[0] = ut[0];
        u[1] = ut[1];
        u[2] = ut[2];
      }
      {
        // the dissipative forces and torques on the owned spheres, for their work in the
        // step's kicks (musen_ledger.h; owned spheres only: where there are ghosts,
        // newton_pair is off and each rank has its own spheres' pairs)
        const int slides = B.slides[b];
        const double fdn[3] = {B.fdn[0][b], B.fdn[1][b], B.fdn[2][b]};
        const double ftd[3] = {B.ftd[0][b], B.ftd[1][b], B.ftd[2][b]};
        const double tdm[3] = {B.tdm[0][b], B.tdm[1][b], B.tdm[2][b]};
        const double fspring[3] = {B.fspring[0][b], B.fspring[1][b], B.fspring[2][b]};
        const double tsm[3] = {B.tsm[0][b], B.tsm[1][b], B.tsm[2][b]};
        if (s < nlocal) {
          state->ledger_touch(s);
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
          state->ledger_touch(d);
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
      const double kt = B.kt[b];
      const double us[3] = {advance ? ut[0] : B.uold[0][b], advance ? ut[1] : B.uold[1][b],
                            advance ? ut[2] : B.uold[2][b]};
      spring += ((newton_pair || j < nlocal) ? 0.5 : 0.25) * kt * dot(us, us);
      if (evflag) {
        // the elastic energy of the contact as it is stored: Hertz's (2/5) F delta and
        // the tangential spring's (1/2) kt |u_t|^2
        const double evdwl = eflag ? (2.0 / 5.0) * fabs(B.fc[b]) * B.overlap[b] + 0.5 * kt * dot(us, us) : 0.0;
        const double sign = s == i ? 1.0 : -1.0;    // force on i
        ev_tally_xyz(i, j, nlocal, newton_pair, evdwl, 0.0, sign * total[0], sign * total[1], sign * total[2],
                     -B.dij[0][b], -B.dij[1][b], -B.dij[2][b]);
      }
    }
    nb = 0;
  };

  // The walk over the list's pairs keeps the touching ones as candidates without a branch
  // on the test (which pairs touch is too irregular for a branch predictor: most of a list
  // is near pairs that do not), and gathers them for the kernel a batch at a time.
  const double *xf = atom->x[0];
  int cand_i[ContactBatch::SIZE + 1], cand_j[ContactBatch::SIZE + 1];
  double *cand_u[ContactBatch::SIZE + 1];
  int nc = 0;
  auto gather = [&]() {
    for (int c = 0; c < nc; c++) {
      const int i = cand_i[c], j = cand_j[c];
      double *u = cand_u[c];
      const int itype = type[i], jtype = type[j];
      // MUSEN's src and dst: the lower id first (selected by masks, without a branch)
      const int lower_i = -(int) (tag[i] < tag[j]);
      const int s = (i & lower_i) | (j & ~lower_i);
      const int d = (j & lower_i) | (i & ~lower_i);
      B.s[nb] = s;
      B.d[nb] = d;
      B.i[nb] = i;
      B.j[nb] = j;
      B.u[nb] = u;
      for (int k = 0; k < 3; k++) {
        B.cv[k][nb] = x[d][k] - x[s][k];    // vContactVector
        B.vs[k][nb] = v[s][k];
        B.vd[k][nb] = v[d][k];
        B.ws[k][nb] = omega[s][k];
        B.wd[k][nb] = omega[d][k];
        B.uold[k][nb] = u[k];
        B.dij[k][nb] = x[j][k] - x[i][k];
      }
      B.r1[nb] = radius[s];
      B.r2[nb] = radius[d];
      B.ms[nb] = rmass[s];
      B.md[nb] = rmass[d];
      B.estar[nb] = estar[itype][jtype];
      B.gstar[nb] = gstar[itype][jtype];
      B.alpha[nb] = alpha[itype][jtype];
      B.mus[nb] = mu_s[itype][jtype];
      B.mur[nb] = mu_r[itype][jtype];
      nb++;
    }
    nc = 0;
    flush();
  };

  const int npair = state->npair;
  const int *pair_ij = state->pair_ij;
  // One pair of the list: touching, a candidate; else its overlap zeroed. Returns the bits
  // of its overlap after that (nonzero: it still carries one), or, for the near list, 1
  // where the pair is within `margin` of touching.
  const double margin = NEAR_MARGIN * neighbor->skin;
  auto visit = [&](const int k, const bool near_test) -> uint64_t {
    const int i = pair_ij[2 * k], j = pair_ij[2 * k + 1];
    const double d0 = xf[3 * j] - xf[3 * i], d1 = xf[3 * j + 1] - xf[3 * i + 1], d2 = xf[3 * j + 2] - xf[3 * i + 2];
    const double radsum = radius[i] + radius[j];
    double *u = u_all + FixMusenContactState::NVALUE * (long) k;
    const double dsq = d0 * d0 + d1 * d1 + d2 * d2;
    const int touch = (radsum * radsum) > dsq;
    // not touching: MUSEN removes the collision, the next contact starts from zero (the
    // bits of the overlap anded with all ones or with zero: +0.0 exactly, without a branch)
    const uint64_t keep = -(uint64_t) (touch | !advance);
    uint64_t carried = 0;
    for (int c = 0; c < 3; c++) {
      uint64_t bits;
      memcpy(&bits, u + c, sizeof bits);
      bits &= keep;
      memcpy(u + c, &bits, sizeof bits);
      carried |= bits;
    }
    cand_i[nc] = i;
    cand_j[nc] = j;
    cand_u[nc] = u;
    nc += touch;
    if (nc == ContactBatch::SIZE) gather();
    return near_test ? carried | (uint64_t) ((radsum + margin) * (radsum + margin) > dsq) : 0;
  };
  // The near list (FixMusenContactState::near): the pairs within `margin` of touching, or
  // carrying an overlap, when it was made. A pair left out cannot touch before one of its
  // spheres has moved margin / 2 since (a little less here, for the rounding), and its
  // overlap is zero: walking it would change nothing. Made again with every neighbour list,
  // after every run, and whenever a sphere (owned or ghost) has moved that far.
  std::vector<int> &near = state->near;
  std::vector<double> &near_x = state->near_x;
  const int ncoord = 3 * (atom->nlocal + atom->nghost);
  bool remake = !state->near_valid || (int) near_x.size() != ncoord;
  if (!remake) {
    const double *x0 = near_x.data();
    double moved = 0.0;    // the largest squared displacement
    for (int c = 0; c < ncoord; c += 3) {
      const double e0 = xf[c] - x0[c], e1 = xf[c + 1] - x0[c + 1], e2 = xf[c + 2] - x0[c + 2];
      const double e = e0 * e0 + e1 * e1 + e2 * e2;
      moved = e > moved ? e : moved;
    }
    remake = !(4.0 * moved < NEAR_SAFE * margin * margin);
  }
  if (remake) {
    near.clear();
    for (int k = 0; k < npair; k++)
      if (visit(k, true)) near.push_back(k);
    near_x.assign(xf, xf + ncoord);
    state->near_valid = 1;
  } else {
    for (const int k : near) visit(k, false);
  }
  if (nc) gather();

  // rolling_cap: each sphere's rolling torque of this step, scaled to stop its spin at most
  if (cap) {
    const double none[3] = {0.0, 0.0, 0.0};
    for (int i = 0; i < nlocal; i++) {
      double *roll = ledger[i] + ledger::ROLLING;
      const double scale = ledger::rolling_cap(roll, none, omega[i], rmass[i], radius[i], dt);
      for (int k = 0; k < 3; k++) {
        roll[k] *= scale;
        torque[i][k] += roll[k];
      }
    }
  }

  if (!advance) {
    ledger::clear(ledger, state->ledger_rows.data(), state->ledger_nrows);
    state->ledger_forget();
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
  // (kept only where a setup can follow this step: musen_replay.h)
  if (!setup && keeper.due(lmp)) save_last(clean ? nullptr : before_f, clean ? nullptr : before_t);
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
