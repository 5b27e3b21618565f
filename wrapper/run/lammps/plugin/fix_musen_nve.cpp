/* See fix_musen_nve.h. */
#include "fix_musen_nve.h"
#include "musen_simd.h"

#include "atom.h"
#include "error.h"
#include "force.h"
#include "update.h"

#ifdef MUSEN_HAVE_AVX2
#include <immintrin.h>
#endif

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
// Over the contiguous arrays, a sphere outside the group kept by a select (not a branch),
// so that the compiler kicks several spheres at once with the same bits.
namespace {
inline __attribute__((always_inline)) void kick_body(double *__restrict v, const double *__restrict f,
                                                     double *__restrict omega, const double *__restrict torque,
                                                     const double *__restrict radius, const double *__restrict rmass,
                                                     const int *__restrict mask, const int groupbit, const int n,
                                                     const double dtf)
{
  for (int i = 0; i < n; i++) {
    const int in = (mask[i] & groupbit) != 0;
    const double dtfm = dtf / rmass[i];
    const double particle_inertia = FixMusenNVE::INERTIA * (radius[i] * radius[i] * rmass[i]);
    const double dtirotate = dtf / particle_inertia;
    for (int k = 0; k < 3; k++) {
      const double vk = v[3 * i + k] + dtfm * f[3 * i + k];
      const double wk = omega[3 * i + k] + dtirotate * torque[3 * i + k];
      v[3 * i + k] = in ? vk : v[3 * i + k];
      omega[3 * i + k] = in ? wk : omega[3 * i + k];
    }
  }
}

#ifdef MUSEN_HAVE_AVX2
// Four spheres at a time: their 12 velocity (spin, position) components are three vectors,
// and each sphere's number goes to its three components by a permutation (what GCC made of
// the loop above was eight spheres an iteration, with blends and permutations for the
// stride of three). The same operations on each number: v + (dtf / m) f,
// omega + (dtf / I) tau, x + dtv v.

// s = [s0 s1 s2 s3] to the components of four spheres: [s0 s0 s0 s1] [s1 s1 s2 s2] [s2 s3 s3 s3]
__attribute__((target("avx2"), always_inline)) inline void spread3(const __m256d s, __m256d out[3])
{
  out[0] = _mm256_permute4x64_pd(s, _MM_SHUFFLE(1, 0, 0, 0));
  out[1] = _mm256_permute4x64_pd(s, _MM_SHUFFLE(2, 2, 1, 1));
  out[2] = _mm256_permute4x64_pd(s, _MM_SHUFFLE(3, 3, 3, 2));
}

// all ones for the components of spheres i..i+3 outside the group (they keep their values)
__attribute__((target("avx2"), always_inline)) inline void outside(const int *mask, const int groupbit, __m256d k[3])
{
  const __m128i out = _mm_cmpeq_epi32(_mm_and_si128(_mm_loadu_si128((const __m128i *) mask), _mm_set1_epi32(groupbit)),
                                      _mm_setzero_si128());
  spread3(_mm256_castsi256_pd(_mm256_cvtepi32_epi64(out)), k);
}

// y + a x on the twelve components at y, x, kept where `keep` is set
__attribute__((target("avx2"), always_inline)) inline void update12(double *y, const double *x, const __m256d a[3],
                                                                    const __m256d keep[3])
{
  for (int q = 0; q < 3; q++) {
    const __m256d yq = _mm256_loadu_pd(y + 4 * q);
    const __m256d yn = _mm256_add_pd(yq, _mm256_mul_pd(a[q], _mm256_loadu_pd(x + 4 * q)));
    _mm256_storeu_pd(y + 4 * q, _mm256_blendv_pd(yn, yq, keep[q]));
  }
}

__attribute__((target("avx2"))) void kick_avx2(double *v, const double *f, double *omega, const double *torque,
                                               const double *radius, const double *rmass, const int *mask,
                                               const int groupbit, const int n, const double dtf)
{
  const __m256d vdtf = _mm256_set1_pd(dtf), vinertia = _mm256_set1_pd(FixMusenNVE::INERTIA);
  int i = 0;
  for (; i + 4 <= n; i += 4) {
    const __m256d m = _mm256_loadu_pd(rmass + i), r = _mm256_loadu_pd(radius + i);
    __m256d dtfm[3], dtirotate[3], keep[3];
    spread3(_mm256_div_pd(vdtf, m), dtfm);
    spread3(_mm256_div_pd(vdtf, _mm256_mul_pd(vinertia, _mm256_mul_pd(_mm256_mul_pd(r, r), m))), dtirotate);
    outside(mask + i, groupbit, keep);
    update12(v + 3 * i, f + 3 * i, dtfm, keep);
    update12(omega + 3 * i, torque + 3 * i, dtirotate, keep);
  }
  // the last spheres (fewer than four)
  kick_body(v + 3 * i, f + 3 * i, omega + 3 * i, torque + 3 * i, radius + i, rmass + i, mask + i, groupbit, n - i,
            dtf);
}

// The drift x + dtv v of the first spheres, four at a time; returns how many it moved (the
// caller moves the others)
__attribute__((target("avx2"))) int drift_avx2(double *x, const double *v, const int *mask, const int groupbit,
                                               const int n, const double dtv)
{
  const __m256d vdtv[3] = {_mm256_set1_pd(dtv), _mm256_set1_pd(dtv), _mm256_set1_pd(dtv)};
  int i = 0;
  for (; i + 4 <= n; i += 4) {
    __m256d keep[3];
    outside(mask + i, groupbit, keep);
    update12(x + 3 * i, v + 3 * i, vdtv, keep);
  }
  return i;
}
#endif

__attribute__((MUSEN_SELECTS)) void kick_plain(double *v, const double *f, double *omega,
                                                              const double *torque, const double *radius,
                                                              const double *rmass, const int *mask,
                                                              const int groupbit, const int n, const double dtf)
{
  kick_body(v, f, omega, torque, radius, rmass, mask, groupbit, n, dtf);
}
}    // namespace

void FixMusenNVE::kick()
{
  int nlocal = atom->nlocal;
  if (igroup == atom->firstgroup) nlocal = atom->nfirst;
  if (nlocal <= 0) return;
  // (atom arrays are contiguous: v[i][k] is v[0][3 i + k])
  double *v = atom->v[0], *omega = atom->omega[0];
  const double *f = atom->f[0], *torque = atom->torque[0];
#ifdef MUSEN_HAVE_AVX2
  const bool avx2 = musen::use_avx2();
  if (avx2) {
    kick_avx2(v, f, omega, torque, atom->radius, atom->rmass, atom->mask, groupbit, nlocal, dtf);
    return;
  }
#endif
  kick_plain(v, f, omega, torque, atom->radius, atom->rmass, atom->mask, groupbit, nlocal, dtf);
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
  int first = 0;
#ifdef MUSEN_HAVE_AVX2
  if (nlocal > 0 && musen::use_avx2()) first = drift_avx2(x[0], v[0], mask, groupbit, nlocal, dtv);
#endif
  for (int i = first; i < nlocal; i++) {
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
