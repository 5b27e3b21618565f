/* Which of the two builds of the plugin's column loops (bond, contacts, kicks) runs: AVX2
   where the processor has it, else SSE2. Both give the bits of the plain scalar loop (no
   FMA); CORESHELL_PLUGIN_SSE2=1 in the environment forces the SSE2 one (read once per
   process), so that a test can show the two agree on a processor with AVX2. */
#ifndef CORESHELL_MUSEN_SIMD_H
#define CORESHELL_MUSEN_SIMD_H

#include <cstdlib>
#include <cstring>

// Where both builds exist (GCC-compatible compilers on x86-64): each column loop is then
// a target("avx2") function and a plain one, chosen by use_avx2().
#if defined(__GNUC__) && defined(__x86_64__)
#define MUSEN_HAVE_AVX2 1
#endif

// The attribute of a column loop whose branches are written as selects: without
// no-trapping-math GCC keeps an operation whose result one side of a select drops behind a
// branch (in case it traps), and the loop does not vectorise. It changes no value: IEEE
// arithmetic without traps.
#define MUSEN_SELECTS optimize("no-trapping-math")

namespace musen {

inline bool use_avx2()
{
#ifdef MUSEN_HAVE_AVX2
  static const bool avx2 = [] {
    const char *forced = std::getenv("CORESHELL_PLUGIN_SSE2");
    if (forced && std::strcmp(forced, "") != 0 && std::strcmp(forced, "0") != 0) return false;
    return (bool) __builtin_cpu_supports("avx2");
  }();
  return avx2;
#else
  return false;
#endif
}

}    // namespace musen

#endif
