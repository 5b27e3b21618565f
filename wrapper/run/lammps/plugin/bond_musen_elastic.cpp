/* See bond_musen_elastic.h and README.md.

   MUSEN's CModelSBElastic::CalculateSB and ConsolidatePart, step by step, in LAMMPS's
   bond loop. MUSEN's vectors and names are kept (left/right, rAC, tempVector, Phi, M) so
   that the two can be read side by side. */
#include "bond_musen_elastic.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_musen_bond_state.h"
#include "fix_musen_broken.h"
#include "musen_simd.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neighbor.h"
#include "update.h"

#include <climits>
#include <cstdint>
#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;

namespace {
constexpr double PI = 3.14159265358979323846;
}    // namespace

namespace LAMMPS_NS {
// One batch of bonds in columns (structure of arrays): what compute_batch reads and writes.
struct BondBatch {
  static constexpr int SIZE = 64;
  static constexpr int NDATA = FixMusenBondState::NDATA;
  // (the kernel's integer columns are 64-bit, as wide as its doubles: with 32-bit ones GCC
  // computes eight bonds an iteration, two registers a value, and spills a third of it)
  int64_t live[SIZE], fresh[SIZE];
  int64_t acts[SIZE];    // live and not broken in this step: its forces act
  int64_t any_break;      // whether a live bond of the batch breaks in this step
  int64_t breaks[SIZE];    // 0 intact, else the criteria met (FixMusenBroken::NORMAL | SHEAR)
  alignas(64) double cb[3][SIZE];    // current bond x_L - x_R [m]
  alignas(64) double dv[3][SIZE];    // v_L - v_R [m/s]
  alignas(64) double wl[3][SIZE];    // spin of L [1/s]
  alignas(64) double wr[3][SIZE];    // spin of R [1/s]
  double *s[NDATA];    // the batch's state, in and out: its part of the state fix's columns
  // its part of the coefficient columns the step reads (E and G only through the derived
  // ones: derive)
  const double *D, *L0, *A, *I, *sigma, *tau, *kTorsion, *kBending, *ktScale, *negAE;
  alignas(64) double F[3][SIZE];     // force on L [N]
  alignas(64) double TL[3][SIZE];    // torque on L [N m]
  alignas(64) double TR[3][SIZE];    // minus the torque on R [N m]
  // the stresses of MUSEN's two criteria [Pa] (recorded for a bond that breaks): normal
  // s |F_n|/A + |M_t| D/(2I), tangential |F_t|/A + |M_n| D/(4I)
  alignas(64) double normal_stress[SIZE];
  alignas(64) double tangential_stress[SIZE];
  alignas(64) double ebond[SIZE];    // stored energy [J], where energy is asked for
  // between the kernel's two loops: the strain, |F_n|^2, |M_t|^2, |F_t|^2, |M_n|^2
  alignas(64) double strain[SIZE], sq_fn[SIZE], sq_mt[SIZE], sq_ft[SIZE], sq_mn[SIZE];
};
}    // namespace LAMMPS_NS

namespace {
constexpr int PB = FixMusenBondState::PREV_BOND;
}

BondMusenElastic::BondMusenElastic(LAMMPS *lmp) :
    Bond(lmp), youngs(nullptr), shear(nullptr), diameter(nullptr), length0(nullptr),
    sigma(nullptr), tau(nullptr), area(nullptr), inertia(nullptr), listcoef(nullptr), listends(nullptr),
    nmax_listcoef(0),
    listcoef_stamp(-1), listcoef_dt(0.0), first_lengths(0), fresh_possible(1), breakage(1),
    id_state(nullptr), id_broken(nullptr), broken_every(0), state(nullptr), broken(nullptr),
    batch(new BondBatch), entry_of(new std::unordered_map<long long, int>), entry_stamp(-1)
{
  partial_flag = 1;    // broken bonds get type 0 and leave the bond list
  writedata = 1;       // write_data keeps the coefficients (not the state: see write_data)
  // single()'s extra values (compute bond/local b1 ... b7): the normal force [N] (positive
  // in tension), the tangential force, torsion and bending moment magnitudes [N, N m],
  // and the three parts of the elastic energy besides the normal one [J] (tangential,
  // torsion, bending)
  single_extra = 7;
  svector = new double[single_extra];
}

BondMusenElastic::~BondMusenElastic()
{
  if (id_state && modify->get_fix_by_id(id_state)) modify->delete_fix(id_state);
  if (id_broken && modify->get_fix_by_id(id_broken)) modify->delete_fix(id_broken);
  delete[] id_state;
  delete[] id_broken;
  delete batch;
  delete entry_of;
  delete[] svector;
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(youngs);
    memory->destroy(shear);
    memory->destroy(diameter);
    memory->destroy(length0);
    memory->destroy(sigma);
    memory->destroy(tau);
    memory->destroy(area);
    memory->destroy(inertia);
  }
  memory->destroy(listcoef);
  memory->destroy(listends);
}

void BondMusenElastic::allocate()
{
  allocated = 1;
  const int np1 = atom->nbondtypes + 1;
  memory->create(youngs, np1, "bond:youngs");
  memory->create(shear, np1, "bond:shear");
  memory->create(diameter, np1, "bond:diameter");
  memory->create(length0, np1, "bond:length0");
  memory->create(sigma, np1, "bond:sigma");
  memory->create(tau, np1, "bond:tau");
  memory->create(area, np1, "bond:area");
  memory->create(inertia, np1, "bond:inertia");
  memory->create(setflag, np1, "bond:setflag");
  for (int i = 1; i < np1; i++) setflag[i] = 0;
}

/* bond_style musen/elastic [breakage standard|alternative|none] [store/local ID N] */
void BondMusenElastic::settings(int narg, char **arg)
{
  int iarg = 0;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "breakage") == 0) {
      if (iarg + 2 > narg) error->all(FLERR, "Illegal bond_style musen/elastic: breakage needs a value");
      if (strcmp(arg[iarg + 1], "standard") == 0) breakage = 1;
      else if (strcmp(arg[iarg + 1], "alternative") == 0) breakage = 2;
      else if (strcmp(arg[iarg + 1], "none") == 0) breakage = 0;
      else
        error->all(FLERR, "Illegal bond_style musen/elastic: breakage must be standard, alternative or none, not {}",
                   arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "store/local") == 0) {
      if (iarg + 3 > narg) error->all(FLERR, "Illegal bond_style musen/elastic: store/local needs an ID and N");
      delete[] id_broken;
      id_broken = utils::strdup(arg[iarg + 1]);
      broken_every = utils::inumeric(FLERR, arg[iarg + 2], false, lmp);
      if (broken_every <= 0) error->all(FLERR, "Illegal bond_style musen/elastic: store/local N must be > 0");
      iarg += 3;
    } else {
      error->all(FLERR, "Illegal bond_style musen/elastic keyword: {}", arg[iarg]);
    }
  }
  // The internal fixes now, so that a dump of the store/local fix can follow; a bond_style
  // given before the simulation box exists (before read_data) gets them at the first run.
  if (domain->box_exist) create_fixes();
}

/* bond_coeff T E G D L0 sigma tau
   E, G: the binder's Young's and shear modulus [Pa]; D: bond diameter [m];
   L0: initial length (centre distance) [m], or NULL: each bond's centre distance at its
   first evaluation; sigma, tau: normal and tangential strength [Pa] */
void BondMusenElastic::coeff(int narg, char **arg)
{
  if (narg != 7)
    error->all(FLERR, "Incorrect args for bond coefficients: bond_coeff T E G D L0 sigma tau (got {} values)",
               narg - 1);
  if (!allocated) allocate();
  int ilo, ihi;
  utils::bounds(FLERR, arg[0], 1, atom->nbondtypes, ilo, ihi, error);
  const char *names[6] = {"E", "G", "D", "L0", "sigma", "tau"};
  double v[6];
  for (int k = 0; k < 6; k++) {
    if (k == 3 && strcmp(arg[k + 1], "NULL") == 0) {
      v[k] = 0.0;    // each bond's own length (the state keeps it)
      continue;
    }
    v[k] = utils::numeric(FLERR, arg[k + 1], false, lmp);
    if (!(v[k] > 0.0))
      error->all(FLERR, "Incorrect args for bond coefficients: {} must be > 0{}, got {}", names[k],
                 k == 3 ? " or NULL (each bond's length at its first evaluation)" : "", arg[k + 1]);
  }
  int count = 0;
  for (int i = ilo; i <= ihi; i++) {
    youngs[i] = v[0];
    shear[i] = v[1];
    diameter[i] = v[2];
    length0[i] = v[3];
    sigma[i] = v[4];
    tau[i] = v[5];
    area[i] = PI * v[2] * v[2] / 4;                  // MUSEN's CrossCut
    inertia[i] = PI * v[2] * v[2] * v[2] * v[2] / 64;    // MUSEN's AxialMoment (I)
    setflag[i] = 1;
    count++;
  }
  if (count == 0) error->all(FLERR, "Incorrect args for bond coefficients");
  // a type with L0 NULL switches the first-length check on (counting all types again at
  // every bond_coeff would be quadratic in the types: a deck gives each bond its own);
  // a NULL later given a value leaves it on, which costs a comparison per bond and no more
  if (v[3] == 0.0) first_lengths = 1;
}

void BondMusenElastic::count_first_lengths()
{
  first_lengths = 0;
  for (int i = 1; i <= atom->nbondtypes; i++)
    if (setflag[i] && length0[i] == 0.0) first_lengths = 1;
}

// The internal fixes (the state, and the broken-bond record of store/local), created by
// settings() or, after read_restart (which does not call settings()), at the first run;
// under the IDs they had, so LAMMPS gives the state fix its atoms' data from the restart.
void BondMusenElastic::create_fixes()
{
  if (!id_state) id_state = utils::strdup("MUSEN_BOND_STATE");
  if (!modify->get_fix_by_id(id_state)) modify->add_fix(std::string(id_state) + " all MUSEN/BOND/STATE");
  if (id_broken && !modify->get_fix_by_id(id_broken))
    modify->add_fix(fmt::format("{} all MUSEN/BROKEN {}", id_broken, broken_every));
}

void BondMusenElastic::init_style()
{
  // Uses the state would not survive: refused, never silently wrong.
  if (force->bond != this)
    error->all(FLERR, "Bond style musen/elastic cannot be a sub-style of bond_style hybrid: its state follows the "
                      "whole bond list (give every bond musen/elastic, or use bpm/rotational with hybrid)");
  if (update->whichflag == 2)
    error->all(FLERR, "Bond style musen/elastic cannot be minimized: MUSEN's bond is incremental (its forces "
                      "depend on the path, not only on the positions) and has no energy to minimize; use run");
  create_fixes();
  listcoef_stamp = -1;    // coefficients may have changed: copy them to the bond list again
  if (!atom->omega_flag || !atom->torque_flag || !atom->radius_flag)
    error->all(FLERR, "Bond style musen/elastic needs atoms with radius, omega and torque (atom_style bpm/sphere)");
  if (!comm->ghost_velocity)
    error->all(FLERR, "Bond style musen/elastic needs ghost velocities: comm_modify vel yes");
  auto fix = modify->get_fix_by_id(id_state);
  state = fix ? dynamic_cast<FixMusenBondState *>(fix) : nullptr;
  if (!state) error->all(FLERR, "Bond style musen/elastic lost its state fix");
  broken = nullptr;
  if (id_broken) {
    fix = modify->get_fix_by_id(id_broken);
    broken = fix ? dynamic_cast<FixMusenBroken *>(fix) : nullptr;
    if (!broken) error->all(FLERR, "Bond style musen/elastic: fix {} is not a MUSEN/BROKEN fix", id_broken);
  }
}

// A type's L0; for L0 NULL (each bond its own, known only once it has been evaluated) the
// largest centre distance of its bonds now, over all ranks (LAMMPS asks this of every
// rank at once, to check the communication cutoff, as bond_style bpm/rotational answers).
double BondMusenElastic::equilibrium_distance(int i)
{
  if (length0[i] > 0.0) return length0[i];
  double longest = 0.0;
  double **x = atom->x;
  for (int a = 0; a < atom->nlocal; a++)
    for (int m = 0; m < atom->num_bond[a]; m++) {
      if (atom->bond_type[a][m] != i) continue;
      const int b = atom->map(atom->bond_atom[a][m]);
      if (b < 0) continue;
      double d[3] = {x[a][0] - x[b][0], x[a][1] - x[b][1], x[a][2] - x[b][2]};
      domain->minimum_image(FLERR, d);
      const double r = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
      if (r > longest) longest = r;
    }
  double all = 0.0;
  MPI_Allreduce(&longest, &all, 1, MPI_DOUBLE, MPI_MAX, world);
  return all;
}

namespace {
// x^2 + y^2 + z^2, in that order (0.0 + x^2 is x^2 exactly: the sum a loop from zero gives)
inline double squared(double x, double y, double z)
{
  return x * x + y * y + z * z;
}

// MUSEN's bond is four linear springs, each carrying its load: the normal force
// E A (r - L0) / L0, the tangential force (G A / L0) u_t, the torsion moment M_n and the
// bending moment M_t, advanced with stiffnesses 2 G I / L0 (G J / L0, J = 2 I) and E I / L0.
// Their stored energy is F^2 / (2 k) each: exact for the normal spring; for the others the
// energy of the spring as it is loaded now (the work put in, where the load grew without
// its frame turning). sq: |u_t|^2, |M_n|^2, |M_t|^2; parts: normal, tangential, torsion,
// bending [J].
inline void spring_energies(double E, double G, double L0, double A, double I, double r, const double *sq,
                            double *parts)
{
  const double dl = r - L0;
  parts[0] = 0.5 * E * A / L0 * dl * dl;
  parts[1] = 0.5 * G * A / L0 * sq[0];
  parts[2] = 0.5 * sq[1] * L0 / (2.0 * G * I);
  parts[3] = 0.5 * sq[2] * L0 / (E * I);
}

// The stored energies of a batch's bonds into B.ebond (E, G, L0, A, I: the batch's part of
// those coefficient columns; st: of the nine state columns u_t, M_n, M_t), the arithmetic
// of stored_energy, several bonds at once (AVX2 where the processor has it: musen_simd.h).
inline __attribute__((always_inline)) void energy_body(BondBatch &B, const int nb, const double *__restrict E,
                                                       const double *__restrict G, const double *__restrict L0,
                                                       const double *__restrict A, const double *__restrict I,
                                                       const double *const *st)
{
  const double *__restrict s0 = st[0], *__restrict s1 = st[1], *__restrict s2 = st[2], *__restrict s3 = st[3],
                            *__restrict s4 = st[4], *__restrict s5 = st[5], *__restrict s6 = st[6],
                            *__restrict s7 = st[7], *__restrict s8 = st[8];
  for (int b = 0; b < nb; b++) {
    const double r = sqrt(squared(B.cb[0][b], B.cb[1][b], B.cb[2][b]));
    const double sq[3] = {squared(s0[b], s1[b], s2[b]), squared(s3[b], s4[b], s5[b]), squared(s6[b], s7[b], s8[b])};
    double p[4];
    spring_energies(E[b], G[b], L0[b], A[b], I[b], r, sq, p);
    B.ebond[b] = p[0] + p[1] + p[2] + p[3];
  }
}

#ifdef MUSEN_HAVE_AVX2
__attribute__((target("avx2"))) void energy_avx2(BondBatch &B, const int nb, const double *E, const double *G,
                                                 const double *L0, const double *A, const double *I,
                                                 const double *const *st)
{
  energy_body(B, nb, E, G, L0, A, I, st);
}
#endif

void energy_columns(BondBatch &B, const int nb, const double *E, const double *G, const double *L0, const double *A,
                    const double *I, const double *const *st)
{
#ifdef MUSEN_HAVE_AVX2
  if (musen::use_avx2()) {
    energy_avx2(B, nb, E, G, L0, A, I, st);
    return;
  }
#endif
  energy_body(B, nb, E, G, L0, A, I, st);
}
}    // namespace

// The bond in list entry n between the local or ghost atoms left and right breaks, by the
// criteria `mode` (FixMusenBroken::NORMAL | SHEAR) at the stresses of MUSEN's two criteria
// [Pa], its ends r [m] apart: it leaves this step's list and the atoms' bond arrays (type
// 0) and is recorded once, with the elastic energy it stored at this step (the energy it
// would have tallied into ebond, from the state just advanced), which it carries away.
void BondMusenElastic::break_bond(int n, int left, int right, int mode, double normal_stress,
                                  double tangential_stress, double r)
{
  int nlocal = atom->nlocal;
  tagint *tag = atom->tag;
  neighbor->bondlist[n][2] = 0;
  int ends[2] = {left, right};
  for (int e = 0; e < 2; e++) {
    int i = ends[e];
    if (i >= nlocal) continue;
    for (int m = 0; m < atom->num_bond[i]; m++)
      if (atom->bond_atom[i][m] == tag[ends[1 - e]]) atom->bond_type[i][m] = 0;
  }
  // With newton_bond off a bond between two ranks is computed (identically) on both:
  // the rank that owns the left atom records it.
  if (broken && (force->newton_bond || left < nlocal))
    broken->add(update->ntimestep, tag[left], tag[right], mode, normal_stress, tangential_stress,
                stored_energy(n, r));
}

// The arithmetic of one batch of bonds, lane by lane: MUSEN's CModelSBElastic::CalculateSB
// (README.md), every operation in the order of MUSEN's code (so a bond gets the same bits
// as in a plain loop over bonds), written over columns so that the compiler computes
// several bonds at once (SSE2, and AVX2 where the processor has it; no FMA, which would
// round differently). A bond whose state must not advance (its first evaluation, or a
// setup) keeps its state.
namespace {
// STEADY: every bond of the batch advances (no first evaluation, no setup), which leaves
// the loop free of branches, so that the compiler vectorises it. RULE: MUSEN's breakage
// criterion (0 none, 1 standard, 2 alternative).
template <bool STEADY, int RULE>
inline __attribute__((always_inline)) void batch_body(BondBatch &B, const int nb, const double dt,
                                                      const int advance)
{
  // the state and coefficient columns are distinct arrays, and each lane touches only
  // its own element of each: no dependence between iterations
  double *__restrict const *S = B.s;
  const double *__restrict D_ = B.D, *__restrict L0_ = B.L0;
  const double *__restrict A_ = B.A, *__restrict I_ = B.I, *__restrict sigma_ = B.sigma, *__restrict tau_ = B.tau;
  const double *__restrict kTorsion_ = B.kTorsion, *__restrict kBending_ = B.kBending,
               *__restrict ktScale_ = B.ktScale, *__restrict negAE_ = B.negAE;
  int64_t any_break = 0;
#pragma GCC ivdep
  for (int b = 0; b < nb; b++) {
    const double cb0 = B.cb[0][b], cb1 = B.cb[1][b], cb2 = B.cb[2][b];
    const double distance = sqrt(cb0 * cb0 + cb1 * cb1 + cb2 * cb2);
    const double r0 = cb0 * 0.5, r1 = cb1 * 0.5, r2 = cb2 * 0.5;    // rAC
    const double c0 = cb0 / distance, c1 = cb1 / distance, c2 = cb2 / distance;    // currentContact
    // (no && or ||, which are branches: the loop must be free of control flow to vectorise)
    const int64_t fresh = STEADY ? 0 : B.fresh[b];
    const int64_t use = STEADY ? 1 : (int64_t) advance & (1 - fresh);
    const double L0 = L0_[b], A = A_[b], I = I_[b];

    // --- the incremental state (MUSEN's advance of the carried vectors) ---
    const double wl0 = B.wl[0][b], wl1 = B.wl[1][b], wl2 = B.wl[2][b];
    const double wr0 = B.wr[0][b], wr1 = B.wr[1][b], wr2 = B.wr[2][b];
    const double ra0 = wl0 - wr0, ra1 = wl1 - wr1, ra2 = wl2 - wr2;    // relAngleVel
    const double sa0 = wl0 + wr0, sa1 = wl1 + wr1, sa2 = wl2 + wr2;    // sumAngleVel
    // tmp = sumAngleVel x rAC; relativeVelocity = v_L - v_R - tmp
    const double t0 = sa1 * r2 - sa2 * r1, t1 = sa2 * r0 - sa0 * r2, t2 = sa0 * r1 - sa1 * r0;
    const double rv0 = B.dv[0][b] - t0, rv1 = B.dv[1][b] - t1, rv2 = B.dv[2][b] - t2;
    const double p0 = S[PB + 0][b], p1 = S[PB + 1][b], p2 = S[PB + 2][b];    // PrevBond
    // tempVector = PrevBond x currentBond
    const double tv0 = p1 * cb2 - p2 * cb1, tv1 = p2 * cb0 - p0 * cb2, tv2 = p0 * cb1 - p1 * cb0;
    const double phiScale = (sa0 * c0 + sa1 * c1 + sa2 * c2) * dt * 0.5;
    const double f0 = c0 * phiScale, f1 = c1 * phiScale, f2 = c2 * phiScale;    // Phi
    const double m00 = 1 + tv2 * f2 + tv1 * f1, m01 = f2 - tv2 - tv1 * f0, m02 = -f1 - tv2 * f0 + tv1;
    const double m10 = tv2 - f2 - tv0 * f1, m11 = tv2 * f2 + 1 + tv0 * f0, m12 = -tv2 * f1 + f0 - tv0;
    const double m20 = -tv1 - tv0 * f2 + f1, m21 = -tv1 * f2 + tv0 - f0, m22 = tv1 * f1 + tv0 * f0 + 1;
    const double vn = c0 * rv0 + c1 * rv1 + c2 * rv2;
    const double wn = c0 * ra0 + c1 * ra1 + c2 * ra2;
    const double tvl0 = rv0 - c0 * vn, tvl1 = rv1 - c1 * vn, tvl2 = rv2 - c2 * vn;    // tangVel
    const double na0 = c0 * wn, na1 = c1 * wn, na2 = c2 * wn;                            // normalAngleVel
    const double ta0 = ra0 - na0, ta1 = ra1 - na1, ta2 = ra2 - na2;                      // tangAngleVel
    const double kTorsion = kTorsion_[b];    // dt 2 I G / L0 (derive)
    const double kBending = kBending_[b];    // dt E I / L0
    // M * vector - increment, for the overlap (0-2), the torsion (3-5), the bending (6-8);
    // unchanged where the state does not advance
    double st[9];
    (void) p0;
#define MUSEN_ROTATE(q, i0, i1, i2)                                                              \
  {                                                                                              \
    const double x0 = S[q][b], x1 = S[q + 1][b], x2 = S[q + 2][b];                         \
    const double y0 = m00 * x0 + m01 * x1 + m02 * x2 - (i0);                                     \
    const double y1 = m10 * x0 + m11 * x1 + m12 * x2 - (i1);                                     \
    const double y2 = m20 * x0 + m21 * x1 + m22 * x2 - (i2);                                     \
    st[q] = STEADY ? y0 : (use ? y0 : x0);                                                       \
    st[q + 1] = STEADY ? y1 : (use ? y1 : x1);                                                   \
    st[q + 2] = STEADY ? y2 : (use ? y2 : x2);                                                   \
    S[q][b] = st[q];                                                                           \
    S[q + 1][b] = st[q + 1];                                                                   \
    S[q + 2][b] = st[q + 2];                                                                   \
  }
    MUSEN_ROTATE(0, tvl0 * dt, tvl1 * dt, tvl2 * dt)
    MUSEN_ROTATE(3, na0 * kTorsion, na1 * kTorsion, na2 * kTorsion)
    MUSEN_ROTATE(6, ta0 * kBending, ta1 * kBending, ta2 * kBending)
#undef MUSEN_ROTATE
    if (STEADY) {
      S[PB + 0][b] = cb0;
      S[PB + 1][b] = cb1;
      S[PB + 2][b] = cb2;
    } else {
      const int64_t newPrev = fresh | (int64_t) advance;
      S[PB + 0][b] = newPrev ? cb0 : p0;
      S[PB + 1][b] = newPrev ? cb1 : p1;
      S[PB + 2][b] = newPrev ? cb2 : p2;
    }

    // --- forces and moments ---
    const double strain = (distance - L0) / L0;
    const double fnScale = negAE_[b] * strain;    // -1 A E strain
    const double n0 = c0 * fnScale, n1 = c1 * fnScale, n2 = c2 * fnScale;    // normalForce
    const double ktScale = ktScale_[b];    // G A / L0
    const double g0 = st[0] * ktScale, g1 = st[1] * ktScale, g2 = st[2] * ktScale;    // tangForce
    B.F[0][b] = n0 + g0;
    B.F[1][b] = n1 + g1;
    B.F[2][b] = n2 + g2;
    // unsymMoment = rAC x tangForce
    const double u0 = r1 * g2 - r2 * g1, u1 = r2 * g0 - r0 * g2, u2 = r0 * g1 - r1 * g0;
    B.TL[0][b] = st[3] + st[6] - u0;
    B.TL[1][b] = st[4] + st[7] - u1;
    B.TL[2][b] = st[5] + st[8] - u2;
    B.TR[0][b] = st[3] + st[6] + u0;
    B.TR[1][b] = st[4] + st[7] + u1;
    B.TR[2][b] = st[5] + st[8] + u2;

    // --- for MUSEN's breakage criteria (the second loop): the squared lengths ---
    B.strain[b] = strain;
    B.sq_fn[b] = squared(n0, n1, n2);
    B.sq_mt[b] = squared(st[6], st[7], st[8]);
    B.sq_ft[b] = squared(g0, g1, g2);
    B.sq_mn[b] = squared(st[3], st[4], st[5]);
  }

  // --- MUSEN's breakage criteria ---
  // (computed whatever the rule, chosen at the end; a loop of their own, so that neither
  // loop needs more registers than the processor has)
#pragma GCC ivdep
  for (int b = 0; b < nb; b++) {
    const double A = A_[b], I = I_[b], strain = B.strain[b];
    const double fl = sqrt(B.sq_fn[b]);
    const double forceLength = strain <= 0 ? -fl : fl;    // negative in compression
    const double D = D_[b];
    const double maxStress1 = forceLength / A;
    const double maxStress2 = sqrt(B.sq_mt[b]) * D / (2.0 * I);
    const double maxTorque1 = sqrt(B.sq_ft[b]) / A;
    const double maxTorque2 = sqrt(B.sq_mn[b]) * D / (4.0 * I);
    const double sigma = sigma_[b], tau = tau_[b];
    const double normalStress = maxStress1 + maxStress2, tangStress = maxTorque1 + maxTorque2;
    B.normal_stress[b] = normalStress;
    B.tangential_stress[b] = tangStress;
    // which criteria hold, as the mode a broken bond is recorded with: NORMAL (normal
    // stress with bending), SHEAR (shear stress with torsion), both where both hold
    const int64_t standard = (int64_t) (normalStress >= sigma) * FixMusenBroken::NORMAL |
        (int64_t) (tangStress >= tau) * FixMusenBroken::SHEAR;
    const int64_t alternative =
        (int64_t) ((maxStress1 >= sigma) | ((maxStress2 >= sigma) & (strain > 0))) * FixMusenBroken::NORMAL |
        (int64_t) ((maxTorque1 >= tau) | (maxTorque2 >= tau)) * FixMusenBroken::SHEAR;
    const int64_t breaks = RULE == 1 ? standard : (RULE == 2 ? alternative : 0);
    B.breaks[b] = breaks;
    B.acts[b] = B.live[b] & (breaks == 0);
    any_break |= B.live[b] & (breaks != 0);
  }
  B.any_break = any_break;
}

template <bool STEADY>
inline __attribute__((always_inline)) void batch_rule(BondBatch &B, const int nb, const double dt,
                                                      const int breakage, const int advance)
{
  if (breakage == 1) batch_body<STEADY, 1>(B, nb, dt, advance);
  else if (breakage == 2) batch_body<STEADY, 2>(B, nb, dt, advance);
  else batch_body<STEADY, 0>(B, nb, dt, advance);
}

// The same code twice: for processors with AVX2 (4 bonds at once) and without (SSE2, 2).
// No FMA (it would round differently), so both give the bits of the scalar arithmetic.
#ifdef MUSEN_HAVE_AVX2
__attribute__((target("avx2"))) void compute_batch_avx2(BondBatch &B, const int nb, const double dt,
                                                        const int breakage, const int advance, const bool steady)
{
  if (steady) batch_rule<true>(B, nb, dt, breakage, advance);
  else batch_rule<false>(B, nb, dt, breakage, advance);
}
#endif

void compute_batch_plain(BondBatch &B, const int nb, const double dt, const int breakage, const int advance,
                         const bool steady)
{
  if (steady) batch_rule<true>(B, nb, dt, breakage, advance);
  else batch_rule<false>(B, nb, dt, breakage, advance);
}

void compute_batch(BondBatch &B, const int nb, const double dt, const int breakage, const int advance,
                   const bool steady)
{
#ifdef MUSEN_HAVE_AVX2
  const bool avx2 = musen::use_avx2();
  if (avx2) {
    compute_batch_avx2(B, nb, dt, breakage, advance, steady);
    return;
  }
#endif
  compute_batch_plain(B, nb, dt, breakage, advance, steady);
}
// The batch's bond vectors, velocity differences and spins from the atoms (x, v, omega:
// contiguous rows of three), and which of its bonds are live (type > 0): ends0/ends1 and
// types are the batch's part of the list's ends and of its entries' types (every third
// int). (Plain pointers that alias nothing else, so the compiler keeps them in registers.)
inline void gather_batch(BondBatch &B, const int *__restrict ends0, const int *__restrict ends1,
                         const int *__restrict types, const int nb, const double *__restrict x,
                         const double *__restrict v, const double *__restrict omega)
{
  for (int b = 0; b < nb; b++) {
    const int l = 3 * ends0[b], r = 3 * ends1[b];
    B.live[b] = types[3 * b] > 0;
    B.cb[0][b] = x[l] - x[r];    // the bond, from right to left
    B.cb[1][b] = x[l + 1] - x[r + 1];
    B.cb[2][b] = x[l + 2] - x[r + 2];
    B.dv[0][b] = v[l] - v[r];
    B.dv[1][b] = v[l + 1] - v[r + 1];
    B.dv[2][b] = v[l + 2] - v[r + 2];
    B.wl[0][b] = omega[l];
    B.wl[1][b] = omega[l + 1];
    B.wl[2][b] = omega[l + 2];
    B.wr[0][b] = omega[r];
    B.wr[1][b] = omega[r + 1];
    B.wr[2][b] = omega[r + 2];
  }
}

// The forces and torques of the batch's acting bonds (B.acts: live, not broken in this step) onto
// their ends, in list order: F and TL on the left end, -F and -TR on the right one, on the
// ends below `owned` (nlocal, or all with newton_bond).
inline void scatter_batch(const BondBatch &B, const int *__restrict ends0, const int *__restrict ends1, const int nb,
                          const int owned, double *__restrict f, double *__restrict torque)
{
  for (int b = 0; b < nb; b++) {
    if (!B.acts[b]) continue;
    const int left = ends0[b], right = ends1[b];
    const double F0 = B.F[0][b], F1 = B.F[1][b], F2 = B.F[2][b];
    if (left < owned) {
      double *__restrict fl = f + 3 * left, *__restrict tl = torque + 3 * left;
      fl[0] += F0;
      fl[1] += F1;
      fl[2] += F2;
      tl[0] += B.TL[0][b];
      tl[1] += B.TL[1][b];
      tl[2] += B.TL[2][b];
    }
    if (right < owned) {
      double *__restrict fr = f + 3 * right, *__restrict tr = torque + 3 * right;
      fr[0] -= F0;
      fr[1] -= F1;
      fr[2] -= F2;
      tr[0] -= B.TR[0][b];
      tr[1] -= B.TR[1][b];
      tr[2] -= B.TR[2][b];
    }
  }
}
}    // namespace

// What MUSEN's CalculateSB computes of list entry n's coefficients alone, each as the step
// would (the same operations in the same order, so the same bits): kTorsion = dt 2 I G / L0,
// kBending = dt E I / L0, the shear stiffness G A / L0 and -1 A E (the normal force over
// the strain).
void BondMusenElastic::derive(int n, double dt)
{
  double *const *c = listcoef;
  const double E = c[0][n], G = c[1][n], L0 = c[3][n], A = c[4][n], I = c[5][n];
  c[8][n] = dt * 2 * I * G / L0;
  c[9][n] = dt * E * I / L0;
  c[10][n] = G * A / L0;
  c[11][n] = -1 * A * E;
}

void BondMusenElastic::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);

  // atom arrays are contiguous: x[i][k] is x[0][3 i + k]
  const double *x = atom->x[0];
  const double *v = atom->v[0];
  const double *omega = atom->omega[0];
  double *f = atom->f[0];
  double *torque = atom->torque[0];
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int newton_bond = force->newton_bond;
  int **bondlist = neighbor->bondlist;
  const int nbondlist = neighbor->nbondlist;
  // the list's entries are rows of three ints in one block: entry n's type is bondtype[3 n]
  const int *bondtype = nbondlist > 0 ? &bondlist[0][2] : nullptr;
  double **store = state->bondstore;    // [k][n]: columns in bond list order
  const double dt = update->dt;
  // LAMMPS's setup (each `run`) evaluates the forces again at the same positions: the
  // state is then used as it is, not advanced, so a run cut into pieces is the same run.
  const int advance = !update->setupflag;
  BondBatch &B = *batch;

  // Once per bond list: each entry's ends (left = the lower atom id, so that every rank
  // and every list order sees a bond the same way round: MUSEN's left sphere is the
  // bond's first) and its coefficients (E, G, D, L0, A, I, sigma, tau), in columns in
  // list order, so that the bond loop reads them in sequence (each bond is its own type,
  // and by type they lie all over memory).
  if (listcoef_stamp != state->list_stamp || nbondlist > nmax_listcoef || dt != listcoef_dt) {
    if (nbondlist > nmax_listcoef) {
      nmax_listcoef = nbondlist + 1024;
      memory->destroy(listcoef);
      memory->destroy(listends);
      memory->create(listcoef, NCOEF, nmax_listcoef, "bond:listcoef");
      memory->create(listends, 2, nmax_listcoef, "bond:listends");
    }
    double *const *c = listcoef;
    for (int n = 0; n < nbondlist; n++) {
      int left = bondlist[n][0], right = bondlist[n][1];
      if (tag[left] > tag[right]) {
        const int t = left;
        left = right;
        right = t;
      }
      listends[0][n] = left;
      listends[1][n] = right;
      const int type = bondlist[n][2];
      if (type <= 0) {
        for (int k = 0; k < NCOEF; k++) c[k][n] = 1.0;    // inert numbers for a lane not used
        continue;
      }
      c[0][n] = youngs[type];
      c[1][n] = shear[type];
      c[2][n] = diameter[type];
      // L0 NULL: the bond's own (0 until its first evaluation, which sets it below)
      c[3][n] = length0[type] > 0.0 ? length0[type] : store[FixMusenBondState::LENGTH0][n];
      c[4][n] = area[type];
      c[5][n] = inertia[type];
      c[6][n] = sigma[type];
      c[7][n] = tau[type];
      derive(n, dt);
    }
    // (the step reads the entries' types flat, as LAMMPS allocates the list: one block)
    if (nbondlist > 0 && bondlist[nbondlist - 1] != bondlist[0] + 3 * (nbondlist - 1))
      error->one(FLERR, "bond musen/elastic: the bond list is not one block of rows of three");
    listcoef_stamp = state->list_stamp;
    listcoef_dt = dt;
    fresh_possible = 1;
  }

  // (each bond of the list advanced below gets its PrevBond, the current bond vector, which
  // is never zero: after a step that advances, no bond of this list is fresh)
  const int fresh_after = advance ? 0 : fresh_possible;
  // (a rank without bonds may have no list columns yet)
  const int *const ends0 = listends ? listends[0] : nullptr, *const ends1 = listends ? listends[1] : nullptr;
  for (int first = 0; first < nbondlist; first += BondBatch::SIZE) {
    const int nb = nbondlist - first < BondBatch::SIZE ? nbondlist - first : BondBatch::SIZE;
    // gather: the batch's ends' positions, velocities and spins; its state and
    // coefficients are contiguous columns. A bond broken since the list was built
    // (type 0) is computed with the others and then ignored.
    int any_fresh = 0;
    gather_batch(B, ends0 + first, ends1 + first, bondtype + 3 * first, nb, x, v, omega);
    // First evaluation (t = 0): MUSEN starts from a zero state. (Possible only until the
    // list's first step that advances; the steady kernel, in a step, does not read them.)
    if (fresh_possible) {
      for (int b = 0; b < nb; b++) {
        const int n = first + b;
        B.fresh[b] = store[PB][n] == 0.0 && store[PB + 1][n] == 0.0 && store[PB + 2][n] == 0.0;
        any_fresh |= (int) (B.fresh[b] & B.live[b]);
      }
    } else if (!advance) {
      for (int b = 0; b < nb; b++) B.fresh[b] = 0;
    }
    // L0 NULL: a bond evaluated for the first time with it takes its centre distance now
    // as its initial length, kept in its state from then on
    if (first_lengths) {
      for (int b = 0; b < nb; b++) {
        const int n = first + b;
        if (B.live[b] && listcoef[3][n] == 0.0) {
          const double r = sqrt(B.cb[0][b] * B.cb[0][b] + B.cb[1][b] * B.cb[1][b] + B.cb[2][b] * B.cb[2][b]);
          store[FixMusenBondState::LENGTH0][n] = r;
          listcoef[3][n] = r;
          derive(n, dt);
        }
      }
    }
    for (int k = 0; k < FixMusenBondState::NDATA; k++) B.s[k] = store[k] + first;
    B.D = listcoef[2] + first;
    B.L0 = listcoef[3] + first;
    B.A = listcoef[4] + first;
    B.I = listcoef[5] + first;
    B.sigma = listcoef[6] + first;
    B.tau = listcoef[7] + first;
    B.kTorsion = listcoef[8] + first;
    B.kBending = listcoef[9] + first;
    B.ktScale = listcoef[10] + first;
    B.negAE = listcoef[11] + first;

    compute_batch(B, nb, dt, breakage, advance, advance && !any_fresh);

    // the bonds that break (they act no more, already in this step), then the forces of
    // the others, in bond list order (the state is already in place; a break touches
    // neither forces nor torques)
    if (B.any_break)
      for (int b = 0; b < nb; b++) {
        if (B.live[b] & (B.breaks[b] != 0)) {
          const int n = first + b;
          break_bond(n, ends0[n], ends1[n], (int) B.breaks[b], B.normal_stress[b], B.tangential_stress[b],
                     sqrt(squared(B.cb[0][b], B.cb[1][b], B.cb[2][b])));
        }
      }
    scatter_batch(B, ends0 + first, ends1 + first, nb, newton_bond ? INT_MAX : nlocal, f, torque);
    // energy and virial (their sums in the same order as the forces')
    if (evflag) {
      // the stored energy of MUSEN's four linear springs, from the state just advanced
      // (only where energy is asked for: the forces are the same either way), for the
      // whole batch in one column loop
      if (eflag) batch_energy(B, first, nb);
      else
        for (int b = 0; b < nb; b++) B.ebond[b] = 0.0;
      if (eflag_global && !eflag_atom && !vflag_either) {
        // only the total: what ev_tally_xyz adds to it, in the same order, without a call
        // per bond
        double sum = energy;
        for (int b = 0; b < nb; b++) {
          if (!B.acts[b]) continue;
          const int n = first + b;
          if (newton_bond) {
            sum += B.ebond[b];
          } else {
            const double half = 0.5 * B.ebond[b];
            if (ends0[n] < nlocal) sum += half;
            if (ends1[n] < nlocal) sum += half;
          }
        }
        energy = sum;
      } else {
        for (int b = 0; b < nb; b++) {
          if (!B.acts[b]) continue;
          const int n = first + b;
          ev_tally_xyz(ends0[n], ends1[n], nlocal, newton_bond, B.ebond[b], B.F[0][b], B.F[1][b], B.F[2][b], B.cb[0][b],
                       B.cb[1][b], B.cb[2][b]);
        }
      }
    }
  }
  fresh_possible = fresh_after;
}

// write_data: the coefficients (a data file has no place for the bond state, which a
// run from it starts at zero: said once, plainly).
void BondMusenElastic::write_data(FILE *fp)
{
  for (int i = 1; i <= atom->nbondtypes; i++) {
    const std::string l0 = length0[i] > 0.0 ? fmt::format("{:.17g}", length0[i]) : std::string("NULL");
    fmt::print(fp, "{} {:.17g} {:.17g} {:.17g} {} {:.17g} {:.17g}\n", i, youngs[i], shear[i], diameter[i], l0,
               sigma[i], tau[i]);
  }
  error->warning(FLERR, "write_data keeps the musen/elastic coefficients but not the bonds' state (tangential "
                        "overlap, torsion and bending moments{}): a run from this data file starts every bond "
                        "unloaded in shear, torsion and bending{}; write_restart keeps it",
                 first_lengths ? ", and the initial lengths of the bonds with L0 NULL" : "",
                 first_lengths ? ", and those with L0 NULL unstretched, at the length they have then" : "");
}

// The settings (breakage rule, store/local ID and interval) and the coefficients; the
// bond state goes with the atoms (FixMusenBondState).
void BondMusenElastic::write_restart(FILE *fp)
{
  fwrite(&breakage, sizeof(int), 1, fp);
  fwrite(&broken_every, sizeof(int), 1, fp);
  const int n = id_broken ? (int) strlen(id_broken) + 1 : 0;
  fwrite(&n, sizeof(int), 1, fp);
  if (n) fwrite(id_broken, sizeof(char), n, fp);
  double *arrays[6] = {youngs, shear, diameter, length0, sigma, tau};
  for (auto *a : arrays) fwrite(&a[1], sizeof(double), atom->nbondtypes, fp);
}

void BondMusenElastic::read_restart(FILE *fp)
{
  allocate();
  int n = 0;
  if (comm->me == 0) {
    utils::sfread(FLERR, &breakage, sizeof(int), 1, fp, nullptr, error);
    utils::sfread(FLERR, &broken_every, sizeof(int), 1, fp, nullptr, error);
    utils::sfread(FLERR, &n, sizeof(int), 1, fp, nullptr, error);
  }
  MPI_Bcast(&breakage, 1, MPI_INT, 0, world);
  MPI_Bcast(&broken_every, 1, MPI_INT, 0, world);
  MPI_Bcast(&n, 1, MPI_INT, 0, world);
  delete[] id_broken;
  id_broken = nullptr;
  if (n > 0) {
    id_broken = new char[n];
    if (comm->me == 0) utils::sfread(FLERR, id_broken, sizeof(char), n, fp, nullptr, error);
    MPI_Bcast(id_broken, n, MPI_CHAR, 0, world);
  }
  double *arrays[6] = {youngs, shear, diameter, length0, sigma, tau};
  for (auto *a : arrays) {
    if (comm->me == 0) utils::sfread(FLERR, &a[1], sizeof(double), atom->nbondtypes, fp, nullptr, error);
    MPI_Bcast(&a[1], atom->nbondtypes, MPI_DOUBLE, 0, world);
  }
  for (int i = 1; i <= atom->nbondtypes; i++) {
    area[i] = PI * diameter[i] * diameter[i] / 4;
    inertia[i] = PI * diameter[i] * diameter[i] * diameter[i] * diameter[i] / 64;
    setflag[i] = 1;
  }
  count_first_lengths();
}

// The stored energy of list entry n's bond [J] (spring_energies), its ends r [m] apart; parts:
// the four springs' shares.
double BondMusenElastic::stored_energy(int n, double r, double *parts) const
{
  double *const *c = listcoef;
  double **store = state->bondstore;
  double sq[3];    // |u_t|^2, |M_n|^2, |M_t|^2
  for (int q = 0; q < 3; q++) sq[q] = squared(store[3 * q][n], store[3 * q + 1][n], store[3 * q + 2][n]);
  double p[4];
  spring_energies(c[0][n], c[1][n], c[3][n], c[4][n], c[5][n], r, sq, p);
  if (parts)
    for (int k = 0; k < 4; k++) parts[k] = p[k];
  return p[0] + p[1] + p[2] + p[3];
}

// stored_energy of the batch's bonds (list entries first ...) into B.ebond, as a column
// loop (the same operations, so the same bits, several bonds at once)
void BondMusenElastic::batch_energy(BondBatch &B, int first, int nb) const
{
  double *const *c = listcoef;
  double **store = state->bondstore;
  const double *st[9];
  for (int k = 0; k < 9; k++) st[k] = store[k] + first;
  energy_columns(B, nb, c[0] + first, c[1] + first, c[3] + first, c[4] + first, c[5] + first, st);
}

// The bond between local atoms i and j (compute bond/local, compute bond): fforce the normal
// force over r (LAMMPS's convention for a central force; MUSEN's tangential force and the
// moments are not central, they come in svector), the returned energy the whole stored one.
// A bond not in this step's list yet (before the first force evaluation of a run) is
// unloaded but for its normal spring; with L0 NULL it is at its initial length.
double BondMusenElastic::single(int type, double rsq, int i, int j, double &fforce)
{
  const double r = sqrt(rsq);
  for (int k = 0; k < single_extra; k++) svector[k] = 0.0;
  int n = -1;    // the bond's list entry, where the list columns exist
  if (state && listcoef && listcoef_stamp == state->list_stamp) {
    tagint *tag = atom->tag;
    if (entry_stamp != state->list_stamp) {
      entry_of->clear();
      int **bondlist = neighbor->bondlist;
      for (int e = 0; e < neighbor->nbondlist; e++) {
        if (bondlist[e][2] <= 0) continue;
        const tagint a = tag[bondlist[e][0]], b = tag[bondlist[e][1]];
        const long long key = ((long long) (a < b ? a : b) << 32) | (long long) (a < b ? b : a);
        (*entry_of)[key] = e;
      }
      entry_stamp = state->list_stamp;
    }
    const tagint a = tag[i], b = tag[j];
    const auto found = entry_of->find(((long long) (a < b ? a : b) << 32) | (long long) (a < b ? b : a));
    if (found != entry_of->end() && neighbor->bondlist[found->second][2] > 0 && listcoef[3][found->second] > 0.0)
      n = found->second;
  }
  const double L0 = n >= 0 ? listcoef[3][n] : (length0[type] > 0.0 ? length0[type] : r);
  const double strain = (r - L0) / L0;
  fforce = -area[type] * youngs[type] * strain / r;
  svector[0] = -fforce * r;
  if (n < 0) return 0.5 * youngs[type] * area[type] / L0 * (r - L0) * (r - L0);
  double parts[4];
  const double energy = stored_energy(n, r, parts);
  double **store = state->bondstore;
  const double G = listcoef[1][n], A = listcoef[4][n];
  double mag[3] = {0.0, 0.0, 0.0};
  for (int q = 0; q < 3; q++) {
    for (int k = 0; k < 3; k++) mag[q] += store[3 * q + k][n] * store[3 * q + k][n];
    mag[q] = sqrt(mag[q]);
  }
  svector[1] = G * A / L0 * mag[0];
  svector[2] = mag[1];
  svector[3] = mag[2];
  svector[4] = parts[1];
  svector[5] = parts[2];
  svector[6] = parts[3];
  return energy;
}
