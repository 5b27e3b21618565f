/* See fix_musen_contact_state.h. */
#include "fix_musen_contact_state.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "force.h"
#include "pair.h"
#include "memory.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "update.h"

#include "musen_ledger.h"

#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

FixMusenContactState::FixMusenContactState(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), list(nullptr), pairstore(nullptr), first(nullptr), pair_ij(nullptr), npair(0), near_valid(0), lastft(nullptr), last_step(-1),
    last_natoms(-1), ledger(nullptr), ledger_step(-1), ledger_nrows(0), spring_now(0.0), spring_stored(0.0), maxpartner(8), nlocal_neigh(0),
    nmax_atom(0), nmax_first(0), nmax_pair(0), list_valid(0), pending(0), atomstate(nullptr),
    ledger_listed(nullptr)
{
  if (narg != 3) error->all(FLERR, "Illegal fix MUSEN/CONTACT/STATE command (internal fix)");
  if (!atom->tag_enable) error->all(FLERR, "pair musen/hertz-mindlin needs atom IDs");
  for (double &s : sums) s = 0.0;
  maxexchange = LAST + 1 + ENTRY * maxpartner;
  maxexchange_dynamic = 1;    // rows widen when a sphere touches more partners
  restart_global = 1;         // the running sums; the list copy written back first
  restart_peratom = 1;        // the contacts, per atom
  grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  atom->add_callback(Atom::RESTART);
}

FixMusenContactState::~FixMusenContactState()
{
  atom->delete_callback(id, Atom::GROW);
  atom->delete_callback(id, Atom::RESTART);
  memory->destroy(atomstate);
  memory->destroy(lastft);
  memory->destroy(ledger);
  memory->destroy(ledger_listed);
  memory->destroy(first);
  memory->sfree(pair_ij);
  memory->sfree(pairstore);
}

int FixMusenContactState::setmask()
{
  return PRE_EXCHANGE | MIN_PRE_EXCHANGE | POST_NEIGHBOR | MIN_POST_NEIGHBOR | POST_RUN | FINAL_INTEGRATE;
}

void FixMusenContactState::init()
{
  pending = musen::ledger::later_integrators(modify, this);
}

// The step's damping and rolling work, with the full-step velocities (musen_ledger.h).
void FixMusenContactState::final_integrate()
{
  if (ledger_step != update->ntimestep) return;
  musen::ledger::settle(ledger, ledger_rows.data(), ledger_nrows, atom->v, atom->omega, atom->f,
                        atom->torque, atom->rmass, atom->radius, atom->mask, pending,
                        0.5 * update->dt * force->ftm2v, update->dt, spring_now, spring_stored, sums);
  ledger_forget();
  ledger_step = -1;
  // the pair style's extra vector (compute pair) holds the sums to the end of this step
  Pair *pair = force->pair_match("musen/hertz-mindlin", 1);
  if (pair && pair->pvector)
    for (int k = 0; k < NSUM; k++) pair->pvector[k] = sums[k];
}

// Rows of ENTRY * n numbers: every row keeps its entries when they widen.
void FixMusenContactState::widen(int n)
{
  if (n <= maxpartner) return;
  int wider = maxpartner;
  while (wider < n) wider *= 2;
  const int old = 1 + ENTRY * maxpartner, now = 1 + ENTRY * wider;
  double **grown = nullptr;
  memory->create(grown, nmax_atom > 0 ? nmax_atom : 1, now, "musen/contact/state:atomstate");
  for (int i = 0; i < nmax_atom; i++) {
    memcpy(grown[i], atomstate[i], old * sizeof(double));
    for (int k = old; k < now; k++) grown[i][k] = 0.0;
  }
  memory->destroy(atomstate);
  atomstate = grown;
  maxpartner = wider;
  maxexchange = LAST + now;
}

void FixMusenContactState::append(int i, tagint partner, const double *u)
{
  int n = static_cast<int>(atomstate[i][0]);
  if (n + 1 > maxpartner) widen(n + 1);
  double *e = &atomstate[i][1 + ENTRY * n];
  e[0] = (double) partner;
  e[1] = u[0];
  e[2] = u[1];
  e[3] = u[2];
  atomstate[i][0] = n + 1;
}

// The list copy to the rows of the owned atoms: each touching pair (u_t not zero; a pair
// whose u_t is zero is the same as a new contact) to both of its atoms that this rank owns.
void FixMusenContactState::store_to_atoms()
{
  if (!list_valid || !list) return;
  tagint *tag = atom->tag;
  const int nlocal = nlocal_neigh < atom->nlocal ? nlocal_neigh : atom->nlocal;
  for (int i = 0; i < atom->nlocal; i++) atomstate[i][0] = 0.0;
  const int inum = list->inum;
  int *ilist = list->ilist;
  int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    if (i >= nlocal) continue;
    const double *u = pairstore + (long) NVALUE * first[i];
    int *jlist = firstneigh[i];
    for (int jj = 0; jj < numneigh[i]; jj++, u += NVALUE) {
      if (u[0] == 0.0 && u[1] == 0.0 && u[2] == 0.0) continue;
      const int j = jlist[jj] & NEIGHMASK;
      append(i, tag[j], u);
      if (j < nlocal) append(j, tag[i], u);
    }
  }
  list_valid = 0;
}

// Each entry of the new list looks its partner up in its atom's row.
void FixMusenContactState::load_from_atoms()
{
  if (!list) return;
  const int inum = list->inum;
  int *ilist = list->ilist;
  int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  if (nlocal > nmax_first) {
    nmax_first = atom->nmax > nlocal ? atom->nmax : nlocal;
    memory->destroy(first);
    memory->create(first, nmax_first, "musen/contact/state:first");
  }
  long total = 0;
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    first[i] = (int) total;
    total += numneigh[i];
  }
  if (total > 0x7fffffffL) error->one(FLERR, "musen/hertz-mindlin: more than 2^31 neighbour pairs on one rank");
  if (total > nmax_pair || pairstore == nullptr) {
    nmax_pair = total + total / 4 + 1024;
    memory->sfree(pairstore);
    pairstore = (double *) memory->smalloc(nmax_pair * NVALUE * sizeof(double), "musen/contact/state:pairstore");
    memory->sfree(pair_ij);
    pair_ij = (int *) memory->smalloc(nmax_pair * 2 * sizeof(int), "musen/contact/state:pair_ij");
  }
  npair = (int) total;
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    int *e = pair_ij + 2L * first[i];
    const int *jlist = firstneigh[i];
    for (int jj = 0; jj < numneigh[i]; jj++) {
      e[2 * jj] = i;
      e[2 * jj + 1] = jlist[jj] & NEIGHMASK;
    }
  }
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    double *u = pairstore + (long) NVALUE * first[i];
    int *jlist = firstneigh[i];
    const int n = static_cast<int>(atomstate[i][0]);
    const double *row = &atomstate[i][1];
    for (int jj = 0; jj < numneigh[i]; jj++, u += NVALUE) {
      u[0] = u[1] = u[2] = 0.0;
      if (n == 0) continue;
      const double partner = (double) tag[jlist[jj] & NEIGHMASK];
      for (int m = 0; m < n; m++) {
        const double *e = row + ENTRY * m;
        if (e[0] == partner) {
          u[0] = e[1];
          u[1] = e[2];
          u[2] = e[3];
          break;
        }
      }
    }
  }
  nlocal_neigh = nlocal;
  list_valid = 1;
  near_valid = 0;
}

void FixMusenContactState::setup_pre_exchange() { store_to_atoms(); }
void FixMusenContactState::pre_exchange() { store_to_atoms(); }
void FixMusenContactState::min_pre_exchange() { store_to_atoms(); }
void FixMusenContactState::setup_post_neighbor() { load_from_atoms(); }
void FixMusenContactState::post_neighbor() { load_from_atoms(); }
void FixMusenContactState::min_post_neighbor() { load_from_atoms(); }

// After a run the rows hold the state (a later command may add, delete or sort atoms);
// the list copy stays valid for a following run without a new list (run ... pre no).
void FixMusenContactState::post_run()
{
  store_to_atoms();
  list_valid = 1;
  near_valid = 0;
}

void FixMusenContactState::grow_arrays(int nmax)
{
  const int width = 1 + ENTRY * maxpartner;
  memory->grow(atomstate, nmax, width, "musen/contact/state:atomstate");
  memory->grow(lastft, nmax, LAST, "musen/contact/state:lastft");
  memory->grow(ledger, nmax, musen::ledger::WIDTH, "musen/contact/state:ledger");
  memory->grow(ledger_listed, nmax, "musen/contact/state:ledger_listed");
  if ((int) ledger_rows.size() < nmax + 1) ledger_rows.resize(nmax + 1);
  for (int i = nmax_atom; i < nmax; i++) {
    ledger_listed[i] = 0;
    for (int k = 0; k < width; k++) atomstate[i][k] = 0.0;
    for (int k = 0; k < LAST; k++) lastft[i][k] = 0.0;
    for (int k = 0; k < musen::ledger::WIDTH; k++) ledger[i][k] = 0.0;
  }
  if (nmax > nmax_atom) nmax_atom = nmax;
}

void FixMusenContactState::copy_arrays(int i, int j, int /*delflag*/)
{
  const int n = static_cast<int>(atomstate[i][0]);
  memcpy(atomstate[j], atomstate[i], (1 + ENTRY * n) * sizeof(double));
  memcpy(lastft[j], lastft[i], LAST * sizeof(double));
}

// per atom: the last forces (LAST numbers), then the row (count, entries)
int FixMusenContactState::pack_exchange(int i, double *buf)
{
  memcpy(buf, lastft[i], LAST * sizeof(double));
  const int n = 1 + ENTRY * static_cast<int>(atomstate[i][0]);
  memcpy(buf + LAST, atomstate[i], n * sizeof(double));
  return LAST + n;
}

int FixMusenContactState::unpack_exchange(int nlocal, double *buf)
{
  memcpy(lastft[nlocal], buf, LAST * sizeof(double));
  const int n = static_cast<int>(buf[LAST]);
  widen(n);
  memcpy(atomstate[nlocal], buf + LAST, (1 + ENTRY * n) * sizeof(double));
  return LAST + 1 + ENTRY * n;
}

// Global part (called on every rank before the atoms are packed): the list copy goes back
// to the rows; rank 0 writes the sums of all ranks.
void FixMusenContactState::write_restart(FILE *fp)
{
  if (list_valid) {
    store_to_atoms();
    list_valid = 1;
  }
  double mine[NSUM + 1], total[NSUM + 1];
  for (int k = 0; k < NSUM; k++) mine[k] = sums[k];
  mine[NSUM] = spring_stored;
  MPI_Allreduce(mine, total, NSUM + 1, MPI_DOUBLE, MPI_SUM, world);
  if (comm->me == 0) {
    int size = (NSUM + 4) * sizeof(double);
    double data[NSUM + 4];
    data[0] = NVALUE;
    for (int k = 0; k < NSUM; k++) data[k + 1] = total[k];
    data[NSUM + 1] = (double) last_step;
    data[NSUM + 2] = (double) last_natoms;
    data[NSUM + 3] = total[NSUM];
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(data, sizeof(double), NSUM + 4, fp);
  }
}

void FixMusenContactState::restart(char *buf)
{
  double data[NSUM + 4];
  memcpy(data, buf, sizeof(data));
  if (static_cast<int>(data[0]) != NVALUE)
    error->all(FLERR, "musen/hertz-mindlin: the restart file's contact history has {} numbers per contact, this "
                      "version {}", static_cast<int>(data[0]), NVALUE);
  for (int k = 0; k < NSUM; k++) sums[k] = comm->me == 0 ? data[k + 1] : 0.0;
  last_step = (bigint) data[NSUM + 1];
  spring_stored = comm->me == 0 ? data[NSUM + 3] : 0.0;
  last_natoms = (bigint) data[NSUM + 2];
}

int FixMusenContactState::pack_restart(int i, double *buf)
{
  const int n = pack_exchange(i, buf + 1);
  buf[0] = n + 1;    // LAMMPS's layout: each fix's part starts with its length
  return n + 1;
}

void FixMusenContactState::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
  m++;
  unpack_exchange(nlocal, &extra[nlocal][m]);
  list_valid = 0;
}

int FixMusenContactState::size_restart(int i) { return LAST + 2 + ENTRY * static_cast<int>(atomstate[i][0]); }

int FixMusenContactState::maxsize_restart()
{
  int most = 0, all = 0;
  for (int i = 0; i < atom->nlocal; i++) {
    const int n = static_cast<int>(atomstate[i][0]);
    if (n > most) most = n;
  }
  MPI_Allreduce(&most, &all, 1, MPI_INT, MPI_MAX, world);
  return LAST + 2 + ENTRY * all;
}

double FixMusenContactState::memory_usage()
{
  return (double) nmax_atom * (LAST + musen::ledger::WIDTH + 1 + ENTRY * maxpartner) * sizeof(double) +
      (double) nmax_atom * sizeof(int) + (double) nmax_pair * NVALUE * sizeof(double) +
      (double) nmax_first * sizeof(int);
}
