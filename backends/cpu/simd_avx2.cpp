// cpu_omp's AVX2 kernel: 8 nodes per vector. Built with -mavx2 (and without -mfma: nothing here may
// fuse a multiply and an add); called only where the CPU has AVX2 (simd_simulator.cpp).
#include <immintrin.h>

#include "simd_kernels.hpp"

namespace sb {
namespace cpu_simd {
namespace {

// __m256 without its may_alias attribute, which a template argument would drop (with a warning).
typedef float F8 __attribute__((vector_size(32)));

struct Avx2 {
  using V = F8;
  using M = F8;  // a lane mask: all ones or all zeros per lane, as the compare instructions give
  static constexpr int W = 8;
  static V set1(float v) { return _mm256_set1_ps(v); }
  static V zero() { return _mm256_setzero_ps(); }
  static V load(const float* p) { return _mm256_loadu_ps(p); }
  static void store(float* p, V v) { _mm256_storeu_ps(p, v); }
  static void store_masked(float* p, V v, M m) { _mm256_maskstore_ps(p, _mm256_castps_si256(m), v); }
  static void stream(float* p, V v) { _mm256_stream_ps(p, v); }  // p 32-byte aligned
  static V sqrt(V v) { return _mm256_sqrt_ps(v); }
  static M gt(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_GT_OQ); }
  static M lt(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
  static M land(M a, M b) { return _mm256_and_ps(a, b); }
  static bool any(M m) { return _mm256_movemask_ps(m) != 0; }
  static V select(M m, V a, V b) { return _mm256_blendv_ps(b, a, m); }  // a where m
  static V zero_unless(M m, V a) { return _mm256_and_ps(m, a); }        // +0 where not m
  static M lanes_between(int lo, int hi) {                              // lanes lo .. hi-1
    const __m256i lane = _mm256_setr_epi32(0, 1, 2, 3, 4, 5, 6, 7);
    return _mm256_castsi256_ps(_mm256_and_si256(_mm256_cmpgt_epi32(lane, _mm256_set1_epi32(lo - 1)),
                                                _mm256_cmpgt_epi32(_mm256_set1_epi32(hi), lane)));
  }
  static M lanes_of(unsigned bits) {  // lane l where bit l is set
    const __m256i bit = _mm256_setr_epi32(1, 2, 4, 8, 16, 32, 64, 128);
    return _mm256_castsi256_ps(
        _mm256_cmpeq_epi32(_mm256_and_si256(_mm256_set1_epi32(static_cast<int>(bits)), bit), bit));
  }
};

}  // namespace

void row_avx2(const Constants& c, const Arrays& a, Pass pass, int iy, const int* pinned, int pinned_count,
              int drag_col) {
  Kernel<Avx2>::run(c, a, pass, iy, pinned, pinned_count, drag_col);
  // Back to code built for SSE with the upper halves of the vector registers clean: GCC leaves them
  // dirty after a call whose argument is a vector (a lane mask), and every legacy SSE instruction
  // after that paid a state-transition penalty (the scalar code after the kernel ran several
  // times slower).
  _mm256_zeroupper();
}

float add_chain_avx2(long long links, float step) {
  const float last = add_chain<Avx2>(links, step);
  _mm256_zeroupper();  // as after the row kernel
  return last;
}

}  // namespace cpu_simd
}  // namespace sb
