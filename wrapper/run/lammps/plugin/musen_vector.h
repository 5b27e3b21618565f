/* MUSEN's vector arithmetic as its contact laws use it (Modules/GeneralSources/Vector3.h,
   MUSENDefinitions.h), shared by pair_style musen/hertz-mindlin and fix musen/wall. */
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

}    // namespace musen

#endif
