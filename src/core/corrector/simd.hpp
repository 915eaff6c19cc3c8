#pragma once
// The vector kernels' target attributes, for the sources that choose AVX2 or AVX-512 at run time
// (kernels() and limit_kernels() say which): corrector_fused.cpp and contact.cpp in this folder, and
// the exact self-intersection query's edge comparisons and refit (src/cgal/intersections.cpp). Each
// lane does the scalar code's operations in its order, and this folder and intersections.cpp are
// built with -ffp-contract=off, so every kernel gives the scalar loops' bits.
#if defined(__x86_64__) && defined(__GNUC__)
#include <immintrin.h>
#define VOLSKIN_SIMD 1
#define VOLSKIN_AVX2 __attribute__((target("avx2")))
#define VOLSKIN_AVX512 __attribute__((target("avx2,avx512f")))
// GCC 12's AVX-512 intrinsics start from _mm512_undefined_pd(), which its own -Wmaybe-uninitialized
// reports (a known false positive of the compiler's headers): code using them sits between these.
#if defined(__clang__)
#define VOLSKIN_AVX512_WARNINGS_OFF
#define VOLSKIN_AVX512_WARNINGS_ON
#else
#define VOLSKIN_AVX512_WARNINGS_OFF _Pragma("GCC diagnostic push") _Pragma("GCC diagnostic ignored \"-Wmaybe-uninitialized\"")
#define VOLSKIN_AVX512_WARNINGS_ON _Pragma("GCC diagnostic pop")
#endif
#endif
