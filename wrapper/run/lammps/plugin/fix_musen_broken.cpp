/* See fix_musen_broken.h. */
#include "fix_musen_broken.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "update.h"

#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

FixMusenBroken::FixMusenBroken(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), nrows(0), nalloc(0), rows(nullptr), energy(0.0)
{
  if (narg != 4) error->all(FLERR, "Illegal fix MUSEN/BROKEN command: fix ID group MUSEN/BROKEN N");
  every = utils::inumeric(FLERR, arg[3], false, lmp);
  if (every <= 0) error->all(FLERR, "Illegal fix MUSEN/BROKEN command: N must be > 0");
  local_flag = 1;
  local_freq = every;
  size_local_cols = NCOLS;
  size_local_rows = 0;
  scalar_flag = 1;      // the energy of the bonds broken so far [J], summed over ranks
  vector_flag = 1;      // the bonds intact now
  size_vector = 1;
  global_freq = 1;
  extscalar = 1;
  extvector = 1;
  restart_global = 1;    // (that sum)
}

FixMusenBroken::~FixMusenBroken()
{
  memory->destroy(rows);
}

int FixMusenBroken::setmask()
{
  return POST_FORCE;
}

void FixMusenBroken::add(bigint step, tagint id1, tagint id2, int mode, double normal_stress,
                         double tangential_stress, double stored)
{
  energy += stored;
  if (nrows >= nalloc) {
    nalloc += 1024;
    memory->grow(rows, nalloc, NCOLS, "musen/broken:rows");
    array_local = rows;
  }
  rows[nrows][0] = (double) step;
  rows[nrows][1] = (double) id1;
  rows[nrows][2] = (double) id2;
  rows[nrows][3] = (double) mode;
  rows[nrows][4] = normal_stress;
  rows[nrows][5] = tangential_stress;
  nrows++;
}

// Bonds break in the force computation; at every N-th step the rows gathered since the
// last publication become the local array that a dump of this step writes.
void FixMusenBroken::post_force(int /*vflag*/)
{
  if (update->ntimestep % every == 0) {
    size_local_rows = nrows;
    nrows = 0;
  }
}

double FixMusenBroken::compute_scalar()
{
  double all = 0.0;
  MPI_Allreduce(&energy, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}

// The bonds intact now, over all ranks: each once (with newton_bond off both atoms list
// it: the one with the lower id counts it).
double FixMusenBroken::compute_vector(int /*n*/)
{
  const int nlocal = atom->nlocal, newton_bond = force->newton_bond;
  const tagint *tag = atom->tag;
  const int *num_bond = atom->num_bond;
  int **bond_type = atom->bond_type;
  tagint **bond_atom = atom->bond_atom;
  bigint mine = 0;
  for (int i = 0; i < nlocal; i++)
    for (int m = 0; m < num_bond[i]; m++) mine += (bond_type[i][m] > 0) & (newton_bond || tag[i] < bond_atom[i][m]);
  bigint all = 0;
  MPI_Allreduce(&mine, &all, 1, MPI_LMP_BIGINT, MPI_SUM, world);
  return (double) all;
}

// Global restart data: the energy of the bonds broken so far (all ranks'; rank 0 carries
// it on).
void FixMusenBroken::write_restart(FILE *fp)
{
  const double all = compute_scalar();
  if (comm->me == 0) {
    int size = sizeof(double);
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(&all, sizeof(double), 1, fp);
  }
}

void FixMusenBroken::restart(char *buf)
{
  double all;
  memcpy(&all, buf, sizeof(double));
  energy = comm->me == 0 ? all : 0.0;
}

double FixMusenBroken::memory_usage()
{
  return (double) nalloc * NCOLS * sizeof(double);
}
