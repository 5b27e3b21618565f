/* See fix_musen_bond_state.h. */
#include "fix_musen_bond_state.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "memory.h"
#include "neighbor.h"

#include <cstdlib>
#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

FixMusenBondState::FixMusenBondState(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), bondstore(nullptr), list_stamp(0), nmax_atom(0), nmax_list(0), list_valid(0),
    atomstate(nullptr), deferred(0), nold(0), nmax_old(0), old_left(nullptr), old_right(nullptr), old_live(nullptr)
{
  if (narg != 3) error->all(FLERR, "Illegal fix MUSEN/BOND/STATE command (internal fix)");
  if (!atom->molecular) error->all(FLERR, "Fix MUSEN/BOND/STATE needs an atom style with bonds");
  maxbond = atom->bond_per_atom;
  if (maxbond < 1) maxbond = 1;
  maxexchange = maxbond * STRIDE;
  restart_global = 1;     // (only to write the list copy back before the atoms are packed)
  restart_peratom = 1;    // the state, per atom and bond slot
  // CORESHELL_PLUGIN_BOND_STATE_VIA_ATOMS=1: every rebuild through the atoms (so that a test
  // can show the two ways give the same run)
  const char *via_atoms = std::getenv("CORESHELL_PLUGIN_BOND_STATE_VIA_ATOMS");
  keep_over_rebuilds = !(via_atoms && std::strcmp(via_atoms, "") != 0 && std::strcmp(via_atoms, "0") != 0);
  grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  atom->add_callback(Atom::RESTART);
}

FixMusenBondState::~FixMusenBondState()
{
  atom->delete_callback(id, Atom::GROW);
  atom->delete_callback(id, Atom::RESTART);
  memory->destroy(atomstate);
  memory->destroy(bondstore);
  memory->destroy(old_left);
  memory->destroy(old_right);
  memory->destroy(old_live);
}

int FixMusenBondState::setmask()
{
  return PRE_EXCHANGE | POST_NEIGHBOR | POST_RUN;
}

// The slot m of atom i's bond with the atom of tag `partner`, or -1.
int FixMusenBondState::slot(int i, tagint partner) const
{
  for (int m = 0; m < atom->num_bond[i]; m++)
    if (atom->bond_atom[i][m] == partner) return m;
  return -1;
}

// List entry n's state into the slot of local atom i's bond with `partner` (if it has one).
void FixMusenBondState::put(int i, tagint partner, int n)
{
  const int m = slot(i, partner);
  if (m < 0) return;
  double *a = &atomstate[i][m * STRIDE];
  for (int k = 0; k < NDATA; k++) a[k] = bondstore[k][n];
  a[NDATA] = (double) partner;    // whose bond this slot's state is
}

void FixMusenBondState::store_to_atoms()
{
  if (!list_valid) return;
  int nlocal = atom->nlocal;
  tagint *tag = atom->tag;
  int **bondlist = neighbor->bondlist;
  for (int n = 0; n < neighbor->nbondlist; n++) {
    int ends[2] = {bondlist[n][0], bondlist[n][1]};
    for (int e = 0; e < 2; e++)
      if (ends[e] < nlocal) put(ends[e], tag[ends[1 - e]], n);
  }
}

void FixMusenBondState::load_from_atoms()
{
  int nbondlist = neighbor->nbondlist;
  if (nbondlist > nmax_list) {
    nmax_list = nbondlist + 1024;
    memory->destroy(bondstore);
    memory->create(bondstore, NDATA, nmax_list, "musen/bond/state:bondstore");
  }
  int nlocal = atom->nlocal;
  tagint *tag = atom->tag;
  int **bondlist = neighbor->bondlist;
  for (int n = 0; n < nbondlist; n++) {
    int i1 = bondlist[n][0], i2 = bondlist[n][1];
    int m = -1, i = -1;
    if (i1 < nlocal) {
      i = i1;
      m = slot(i1, tag[i2]);
    }
    if (m < 0 && i2 < nlocal) {
      i = i2;
      m = slot(i2, tag[i1]);
    }
    if (m < 0) error->one(FLERR, "musen/elastic: bond {}-{} has no stored state", tag[i1], tag[i2]);
    const double *a = &atomstate[i][m * STRIDE];
    const tagint partner = i == i1 ? tag[i2] : tag[i1];
    // A slot whose state belongs to another bond (delete_bonds, then create_bonds into the
    // freed slot) or to none: the bond is new, and starts from MUSEN's zero state.
    const int own = a[NDATA] == (double) partner;
    for (int k = 0; k < NDATA; k++) bondstore[k][n] = own ? a[k] : 0.0;
  }
  list_valid = 1;
  list_stamp++;
}

// The list copy's entries by their atoms' ids, and which were live, before a rebuild on one
// rank (the atoms' copy is not written: take_list)
void FixMusenBondState::keep_list()
{
  const int n = neighbor->nbondlist;
  if (n > nmax_old) {
    nmax_old = n + 1024;
    memory->destroy(old_left);
    memory->destroy(old_right);
    memory->destroy(old_live);
    memory->create(old_left, nmax_old, "musen/bond/state:old_left");
    memory->create(old_right, nmax_old, "musen/bond/state:old_right");
    memory->create(old_live, nmax_old, "musen/bond/state:old_live");
  }
  const tagint *tag = atom->tag;
  int **bondlist = neighbor->bondlist;
  for (int k = 0; k < n; k++) {
    old_left[k] = tag[bondlist[k][0]];
    old_right[k] = tag[bondlist[k][1]];
    old_live[k] = bondlist[k][2] > 0;
  }
  nold = n;
}

// After the rebuild: where the new list is the kept one's live entries, in order, each entry
// takes its state (moved down its column, so in place); false where one differs (the atoms
// were sorted, a bond appeared: the caller goes through the atoms).
bool FixMusenBondState::take_list()
{
  const int n = neighbor->nbondlist;
  const tagint *tag = atom->tag;
  int **bondlist = neighbor->bondlist;
  int p = 0;
  for (int k = 0; k < n; k++) {
    while (p < nold && !old_live[p]) p++;
    if (p >= nold || tag[bondlist[k][0]] != old_left[p] || tag[bondlist[k][1]] != old_right[p]) return false;
    p++;
  }
  for (; p < nold; p++)
    if (old_live[p]) return false;    // a live bond left the list
  p = 0;
  for (int k = 0; k < n; k++) {
    while (!old_live[p]) p++;
    if (p != k)
      for (int q = 0; q < NDATA; q++) bondstore[q][k] = bondstore[q][p];
    p++;
  }
  list_valid = 1;
  list_stamp++;
  return true;
}

// The kept list copy to the atoms, found by their ids (store_to_atoms for the list before
// the rebuild)
void FixMusenBondState::store_kept_to_atoms()
{
  const int nlocal = atom->nlocal;
  for (int k = 0; k < nold; k++) {
    const tagint ids[2] = {old_left[k], old_right[k]};
    for (int e = 0; e < 2; e++) {
      const int i = atom->map(ids[e]);
      if (i >= 0 && i < nlocal) put(i, ids[1 - e], k);
    }
  }
}

// (a setup always goes through the atoms: a rebuild's pre_exchange and post_neighbor come in
// the same step, so none is pending here)
void FixMusenBondState::setup_pre_exchange() { store_to_atoms(); }

// On one rank no atom leaves before the rebuild, so the list copy waits for the new list
// (take_list) instead of going to the atoms and back: a rebuild's cost was mostly those two
// passes over the atoms' rows, scattered in memory.
void FixMusenBondState::pre_exchange()
{
  deferred = keep_over_rebuilds && comm->nprocs == 1 && list_valid && nmax_list > 0;
  if (deferred) keep_list();
  else store_to_atoms();
}

void FixMusenBondState::setup_post_neighbor() { load_from_atoms(); }

void FixMusenBondState::post_neighbor()
{
  if (deferred) {
    deferred = 0;
    if (neighbor->nbondlist <= nmax_list && take_list()) return;
    store_kept_to_atoms();
  }
  load_from_atoms();
}

void FixMusenBondState::post_run() { store_to_atoms(); }

void FixMusenBondState::grow_arrays(int nmax)
{
  memory->grow(atomstate, nmax, maxbond * STRIDE, "musen/bond/state:atomstate");
  for (int i = nmax_atom; i < nmax; i++)
    for (int k = 0; k < maxbond * STRIDE; k++) atomstate[i][k] = 0.0;
  if (nmax > nmax_atom) nmax_atom = nmax;
}

// More bond slots per atom than when the fix was made (read_data ... extra/bond/per/atom,
// read_data add): the rows widen, every slot keeping its index and state.
void FixMusenBondState::init()
{
  if (atom->bond_per_atom <= maxbond) return;
  store_to_atoms();
  const int wider = atom->bond_per_atom;
  double **grown = nullptr;
  memory->create(grown, nmax_atom > 0 ? nmax_atom : 1, wider * STRIDE, "musen/bond/state:atomstate");
  for (int i = 0; i < nmax_atom; i++) {
    for (int k = 0; k < wider * STRIDE; k++) grown[i][k] = k < maxbond * STRIDE ? atomstate[i][k] : 0.0;
  }
  memory->destroy(atomstate);
  atomstate = grown;
  maxbond = wider;
  maxexchange = maxbond * STRIDE;
  list_valid = 0;
}

void FixMusenBondState::copy_arrays(int i, int j, int /*delflag*/)
{
  memcpy(atomstate[j], atomstate[i], maxbond * STRIDE * sizeof(double));
}

int FixMusenBondState::pack_exchange(int i, double *buf)
{
  for (int k = 0; k < maxbond * STRIDE; k++) buf[k] = atomstate[i][k];
  return maxbond * STRIDE;
}

int FixMusenBondState::unpack_exchange(int nlocal, double *buf)
{
  for (int k = 0; k < maxbond * STRIDE; k++) atomstate[nlocal][k] = buf[k];
  return maxbond * STRIDE;
}

// Called before the atoms are packed (a restart's global part comes first), on every
// rank: the state the bond style has advanced in the list copy goes back to the atoms.
// Written: the layout (NDATA, slots per atom), checked when it is read.
void FixMusenBondState::write_restart(FILE *fp)
{
  store_to_atoms();
  if (comm->me == 0) {
    int layout[2] = {STRIDE, maxbond};
    int size = sizeof(layout);
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(layout, sizeof(int), 2, fp);
  }
}

void FixMusenBondState::restart(char *buf)
{
  int layout[2];
  memcpy(layout, buf, sizeof(layout));
  if (layout[0] != STRIDE || layout[1] != maxbond)
    error->all(FLERR, "musen/elastic: the restart file's bond state has {} numbers for {} bonds per atom, this "
                      "run {} for {} (bond_per_atom must stay as it was written; a file of an older plugin has other numbers)", layout[0], layout[1], STRIDE,
               maxbond);
}

int FixMusenBondState::pack_restart(int i, double *buf)
{
  const int n = maxbond * STRIDE;
  buf[0] = n + 1;    // LAMMPS's layout: each fix's part starts with its length
  for (int k = 0; k < n; k++) buf[k + 1] = atomstate[i][k];
  return n + 1;
}

void FixMusenBondState::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
  m++;
  for (int k = 0; k < maxbond * STRIDE; k++) atomstate[nlocal][k] = extra[nlocal][m++];
  list_valid = 0;
}

int FixMusenBondState::size_restart(int /*i*/) { return maxbond * STRIDE + 1; }
int FixMusenBondState::maxsize_restart() { return maxbond * STRIDE + 1; }

double FixMusenBondState::memory_usage()
{
  return (double) nmax_atom * maxbond * STRIDE * sizeof(double) +
      (double) nmax_list * NDATA * sizeof(double);
}
