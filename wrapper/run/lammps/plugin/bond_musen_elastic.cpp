/* See bond_musen_elastic.h and README.md.

   MUSEN's CModelSBElastic::CalculateSB and ConsolidatePart, step by step, in LAMMPS's
   bond loop. MUSEN's vectors and names are kept (left/right, rAC, tempVector, Phi, M) so
   that the two can be read side by side. */
#include "bond_musen_elastic.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "fix_musen_bond_state.h"
#include "fix_musen_broken.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neighbor.h"
#include "update.h"

#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;

namespace {
constexpr double PI = 3.14159265358979323846;

inline void cross(const double *a, const double *b, double *c)
{
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}
inline double dot(const double *a, const double *b)
{
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
inline double length(const double *a)
{
  return sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2]);
}
// out = M * v (row-major 3x3)
inline void matvec(const double M[3][3], const double *v, double *out)
{
  out[0] = M[0][0] * v[0] + M[0][1] * v[1] + M[0][2] * v[2];
  out[1] = M[1][0] * v[0] + M[1][1] * v[1] + M[1][2] * v[2];
  out[2] = M[2][0] * v[0] + M[2][1] * v[1] + M[2][2] * v[2];
}
}    // namespace

BondMusenElastic::BondMusenElastic(LAMMPS *lmp) :
    Bond(lmp), youngs(nullptr), shear(nullptr), diameter(nullptr), length0(nullptr),
    sigma(nullptr), tau(nullptr), area(nullptr), inertia(nullptr), breakage(1),
    id_state(nullptr), id_broken(nullptr), broken_every(0), state(nullptr), broken(nullptr)
{
  partial_flag = 1;    // broken bonds get type 0 and leave the bond list
  writedata = 0;
}

BondMusenElastic::~BondMusenElastic()
{
  if (id_state && modify->get_fix_by_id(id_state)) modify->delete_fix(id_state);
  if (id_broken && modify->get_fix_by_id(id_broken)) modify->delete_fix(id_broken);
  delete[] id_state;
  delete[] id_broken;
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

  if (!id_state) {
    id_state = utils::strdup("MUSEN_BOND_STATE");
    if (!modify->get_fix_by_id(id_state)) modify->add_fix(std::string(id_state) + " all MUSEN/BOND/STATE");
  }
  if (id_broken && !modify->get_fix_by_id(id_broken))
    modify->add_fix(fmt::format("{} all MUSEN/BROKEN {}", id_broken, broken_every));
}

/* bond_coeff T E G D L0 sigma tau
   E, G: the binder's Young's and shear modulus [Pa]; D: bond diameter [m];
   L0: initial length (centre distance) [m]; sigma, tau: normal and tangential strength [Pa] */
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
    v[k] = utils::numeric(FLERR, arg[k + 1], false, lmp);
    if (!(v[k] > 0.0))
      error->all(FLERR, "Incorrect args for bond coefficients: {} must be > 0, got {}", names[k], arg[k + 1]);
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
}

void BondMusenElastic::init_style()
{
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

double BondMusenElastic::equilibrium_distance(int i)
{
  return length0[i];
}

// The bond in list entry n between the local or ghost atoms left and right breaks: it
// leaves this step's list and the atoms' bond arrays (type 0) and is recorded once.
void BondMusenElastic::break_bond(int n, int left, int right)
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
  if (broken && (force->newton_bond || left < nlocal)) broken->add(update->ntimestep, tag[left], tag[right]);
}

void BondMusenElastic::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);

  double **x = atom->x;
  double **v = atom->v;
  double **omega = atom->omega;
  double **f = atom->f;
  double **torque = atom->torque;
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int newton_bond = force->newton_bond;
  int **bondlist = neighbor->bondlist;
  const int nbondlist = neighbor->nbondlist;
  double **store = state->bondstore;
  const double dt = update->dt;
  // LAMMPS's setup (each `run`) evaluates the forces again at the same positions: the
  // state is then used as it is, not advanced, so a run cut into pieces is the same run.
  const bool advance = !update->setupflag;

  for (int n = 0; n < nbondlist; n++) {
    const int type = bondlist[n][2];
    if (type <= 0) continue;
    // MUSEN's left sphere is the bond's first; here the one with the lower atom id, so
    // that every rank and every bond list order sees the bond the same way round.
    int left = bondlist[n][0], right = bondlist[n][1];
    if (tag[left] > tag[right]) {
      int t = left;
      left = right;
      right = t;
    }
    double *s = store[n];
    double *tangOverlap = s + FixMusenBondState::OVERLAP;
    double *normalMoment = s + FixMusenBondState::NORMAL_MOMENT;
    double *tangMoment = s + FixMusenBondState::TANGENTIAL_MOMENT;
    double *prevBond = s + FixMusenBondState::PREV_BOND;

    // the bond in the global coordinate system, from right to left
    double currentBond[3] = {x[left][0] - x[right][0], x[left][1] - x[right][1], x[left][2] - x[right][2]};
    const double distance = length(currentBond);
    double rAC[3] = {currentBond[0] * 0.5, currentBond[1] * 0.5, currentBond[2] * 0.5};
    double currentContact[3] = {currentBond[0] / distance, currentBond[1] / distance, currentBond[2] / distance};

    const bool fresh = prevBond[0] == 0.0 && prevBond[1] == 0.0 && prevBond[2] == 0.0;
    if (fresh) {
      // First evaluation (t = 0): MUSEN starts from a zero state.
      prevBond[0] = currentBond[0];
      prevBond[1] = currentBond[1];
      prevBond[2] = currentBond[2];
    } else if (advance) {
      double relAngleVel[3], sumAngleVel[3], tmp[3], relativeVelocity[3];
      for (int k = 0; k < 3; k++) {
        relAngleVel[k] = omega[left][k] - omega[right][k];
        sumAngleVel[k] = omega[left][k] + omega[right][k];
      }
      cross(sumAngleVel, rAC, tmp);
      for (int k = 0; k < 3; k++) relativeVelocity[k] = v[left][k] - v[right][k] - tmp[k];

      double tv[3];    // MUSEN's tempVector = PrevBond x currentBond (not normalised)
      cross(prevBond, currentBond, tv);
      const double phiScale = dot(sumAngleVel, currentContact) * dt * 0.5;
      double phi[3] = {currentContact[0] * phiScale, currentContact[1] * phiScale, currentContact[2] * phiScale};
      const double M[3][3] = {
          {1 + tv[2] * phi[2] + tv[1] * phi[1], phi[2] - tv[2] - tv[1] * phi[0], -phi[1] - tv[2] * phi[0] + tv[1]},
          {tv[2] - phi[2] - tv[0] * phi[1], tv[2] * phi[2] + 1 + tv[0] * phi[0], -tv[2] * phi[1] + phi[0] - tv[0]},
          {-tv[1] - tv[0] * phi[2] + phi[1], -tv[1] * phi[2] + tv[0] - phi[0], tv[1] * phi[1] + tv[0] * phi[0] + 1}};

      const double vn = dot(currentContact, relativeVelocity);
      const double wn = dot(currentContact, relAngleVel);
      double tangVel[3], normalAngleVel[3], tangAngleVel[3];
      for (int k = 0; k < 3; k++) {
        tangVel[k] = relativeVelocity[k] - currentContact[k] * vn;
        normalAngleVel[k] = currentContact[k] * wn;
        tangAngleVel[k] = relAngleVel[k] - normalAngleVel[k];
      }
      const double L0 = length0[type];
      const double kTorsion = dt * 2 * inertia[type] * shear[type] / L0;
      const double kBending = dt * youngs[type] * inertia[type] / L0;
      double rotated[3];
      matvec(M, tangOverlap, rotated);
      for (int k = 0; k < 3; k++) tangOverlap[k] = rotated[k] - tangVel[k] * dt;
      matvec(M, normalMoment, rotated);
      for (int k = 0; k < 3; k++) normalMoment[k] = rotated[k] - normalAngleVel[k] * kTorsion;
      matvec(M, tangMoment, rotated);
      for (int k = 0; k < 3; k++) tangMoment[k] = rotated[k] - tangAngleVel[k] * kBending;
      prevBond[0] = currentBond[0];
      prevBond[1] = currentBond[1];
      prevBond[2] = currentBond[2];
    }

    const double A = area[type], L0 = length0[type];
    const double strain = (distance - L0) / L0;
    const double fnScale = -1 * A * youngs[type] * strain;
    double normalForce[3] = {currentContact[0] * fnScale, currentContact[1] * fnScale, currentContact[2] * fnScale};
    const double ktScale = shear[type] * A / L0;
    double tangForce[3] = {tangOverlap[0] * ktScale, tangOverlap[1] * ktScale, tangOverlap[2] * ktScale};
    double totalForce[3] = {normalForce[0] + tangForce[0], normalForce[1] + tangForce[1],
                            normalForce[2] + tangForce[2]};
    double unsymMoment[3];
    cross(rAC, tangForce, unsymMoment);

    if (breakage) {
      double forceLength = length(normalForce);
      if (strain <= 0) forceLength *= -1;    // compression
      const double I = inertia[type], D = diameter[type];
      const double maxStress1 = forceLength / A;
      const double maxStress2 = length(tangMoment) * D / (2.0 * I);
      const double maxTorque1 = length(tangForce) / A;
      const double maxTorque2 = length(normalMoment) * D / (4.0 * I);
      bool breaks = false;
      if (breakage == 1)
        breaks = maxStress1 + maxStress2 >= sigma[type] || maxTorque1 + maxTorque2 >= tau[type];
      else
        breaks = maxStress1 >= sigma[type] || (maxStress2 >= sigma[type] && strain > 0) ||
            maxTorque1 >= tau[type] || maxTorque2 >= tau[type];
      if (breaks) {
        break_bond(n, left, right);
        continue;    // a bond that breaks acts no more, already in this step
      }
    }

    if (newton_bond || left < nlocal) {
      for (int k = 0; k < 3; k++) {
        f[left][k] += totalForce[k];
        torque[left][k] += normalMoment[k] + tangMoment[k] - unsymMoment[k];
      }
    }
    if (newton_bond || right < nlocal) {
      for (int k = 0; k < 3; k++) {
        f[right][k] -= totalForce[k];
        torque[right][k] -= normalMoment[k] + tangMoment[k] + unsymMoment[k];
      }
    }
    if (evflag)
      ev_tally_xyz(left, right, nlocal, newton_bond, 0.0, totalForce[0], totalForce[1], totalForce[2],
                   currentBond[0], currentBond[1], currentBond[2]);
  }
}

void BondMusenElastic::write_restart(FILE *fp)
{
  fwrite(&breakage, sizeof(int), 1, fp);
  double *arrays[6] = {youngs, shear, diameter, length0, sigma, tau};
  for (auto *a : arrays) fwrite(&a[1], sizeof(double), atom->nbondtypes, fp);
}

void BondMusenElastic::read_restart(FILE *fp)
{
  allocate();
  if (comm->me == 0) utils::sfread(FLERR, &breakage, sizeof(int), 1, fp, nullptr, error);
  MPI_Bcast(&breakage, 1, MPI_INT, 0, world);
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
}

// The normal force alone (the incremental parts need the bond's history).
double BondMusenElastic::single(int type, double rsq, int /*i*/, int /*j*/, double &fforce)
{
  const double r = sqrt(rsq);
  const double strain = (r - length0[type]) / length0[type];
  fforce = -area[type] * youngs[type] * strain / r;
  return 0.0;
}
