/* MUSEN's vector arithmetic as its contact laws use it (Modules/GeneralSources/Vector3.h,
   MUSENDefinitions.h), and the steps its particle-particle and particle-wall Hertz-Mindlin
   share, written once for pair_style musen/hertz-mindlin and fix musen/wall. */
#ifndef CORESHELL_MUSEN_VECTOR_H
#define CORESHELL_MUSEN_VECTOR_H

#include <cmath>

namespace musen {

constexpr double SQRT_5_6_2 = 1.825741858350553711523232609336;    // MUSEN's _2_SQRT_5_6
constexpr double MIN_SIGNIFICANT = 1e-100;    // MUSEN's CVector3::IsSignificant for doubles
constexpr double PI = 3.14159265358979323846;

inline bool significant(const double *v)
{
  return std::fabs(v[0]) > MIN_SIGNIFICANT || std::fabs(v[1]) > MIN_SIGNIFICANT || std::fabs(v[2]) > MIN_SIGNIFICANT;
}
inline double dot(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
// MUSEN's a * b of two vectors
inline void cross(const double *a, const double *b, double *c)
{
  c[0] = a[1] * b[2] - a[2] * b[1];
  c[1] = a[2] * b[0] - a[0] * b[2];
  c[2] = a[0] * b[1] - a[1] * b[0];
}
// SimplifiedScene::CalculateInteractionProperty: alpha = ln e / sqrt(pi^2 + ln^2 e)
inline double alpha_of(double e) { return std::log(e) / std::sqrt(PI * PI + std::pow(std::log(e), 2)); }

// The carried tangential overlap u rotated into the contact plane of normal n with its
// length kept (when the projection is significant), then advanced by the tangential
// relative velocity tv over dt: ut (CalculatePP and CalculatePW alike).
inline void advance_overlap(const double *u, const double *n, const double *tv, double dt, double *ut)
{
  const double nu = dot(n, u);
  double rot[3] = {u[0] - n[0] * nu, u[1] - n[1] * nu, u[2] - n[2] * nu};
  if (significant(rot)) {
    const double scale = std::sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2]) /
        std::sqrt(rot[0] * rot[0] + rot[1] * rot[1] + rot[2] * rot[2]);
    rot[0] *= scale;
    rot[1] *= scale;
    rot[2] *= scale;
  }
  ut[0] = rot[0] + tv[0] * dt;
  ut[1] = rot[1] + tv[1] * dt;
  ut[2] = rot[2] + tv[2] * dt;
}

// MUSEN's rolling torque on a sphere of radius r and spin w at a contact of elastic normal
// force fc: -mu_r |fc| r w/|w| where w is significant, else none. Returns |w| (0 if none).
inline double rolling_torque(const double *w, double mu_r, double fc, double r, double *roll)
{
  roll[0] = roll[1] = roll[2] = 0.0;
  if (!significant(w)) return 0.0;
  const double w_len = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
  const double scale = -mu_r * std::fabs(fc) * r / w_len;
  for (int k = 0; k < 3; k++) roll[k] = w[k] * scale;
  return w_len;
}

}    // namespace musen

#endif
