// cpu_omp's AVX-512 kernel: 16 nodes per vector. Built with -mavx512f (AVX-512 Foundation only);
// called only where the CPU and the OS have it (simd_simulator.cpp). Host code is compiled with
// -ffp-contract=off, so although -mavx512f allows FMA instructions, no multiply and add fuse.
#include <immintrin.h>

#include "simd_kernels.hpp"

namespace sb {
namespace cpu_simd {
namespace {

// __m512 without its may_alias attribute, which a template argument would drop (with a warning).
typedef float F16 __attribute__((vector_size(64)));

struct Avx512 {
  using V = F16;
  using M = __mmask16;
  static constexpr int W = 16;
  static V set1(float v) { return _mm512_set1_ps(v); }
  static V zero() { return _mm512_setzero_ps(); }
  static V load(const float* p) { return _mm512_loadu_ps(p); }
  static void store(float* p, V v) { _mm512_storeu_ps(p, v); }
  static void store_masked(float* p, V v, M m) { _mm512_mask_storeu_ps(p, m, v); }
  static void stream(float* p, V v) { _mm512_stream_ps(p, v); }  // p 64-byte aligned
  // Every lane; the maskz form because GCC 12 warns about _mm512_sqrt_ps's undefined pass-through.
  static V sqrt(V v) { return _mm512_maskz_sqrt_ps(0xFFFF, v); }
  static M gt(V a, V b) { return _mm512_cmp_ps_mask(a, b, _CMP_GT_OQ); }
  static M lt(V a, V b) { return _mm512_cmp_ps_mask(a, b, _CMP_LT_OQ); }
  static M land(M a, M b) { return static_cast<M>(a & b); }
  static bool any(M m) { return m != 0; }
  static V select(M m, V a, V b) { return _mm512_mask_blend_ps(m, b, a); }  // a where m
  static V zero_unless(M m, V a) { return _mm512_maskz_mov_ps(m, a); }      // +0 where not m
  static M lanes_between(int lo, int hi) {                                  // lanes lo .. hi-1
    return hi <= lo ? M(0) : static_cast<M>((0xFFFFu << lo) & (0xFFFFu >> (16 - hi)));
  }
  static M lanes_of(unsigned bits) { return static_cast<M>(bits); }  // lane l where bit l is set
};

}  // namespace

void row_avx512(const Constants& c, const Arrays& a, Pass pass, int iy, const int* pinned, int pinned_count,
                int drag_col) {
  Kernel<Avx512>::run(c, a, pass, iy, pinned, pinned_count, drag_col);
  // Back to code built for SSE with the upper halves of the vector registers clean: GCC leaves them
  // dirty after a call whose argument is a vector (a lane mask), and every legacy SSE instruction
  // after that paid a state-transition penalty (the scalar code after the kernel ran several
  // times slower).
  _mm256_zeroupper();
}

float add_chain_avx512(long long links, float step) {
  const float last = add_chain<Avx512>(links, step);
  _mm256_zeroupper();  // as after the row kernel
  return last;
}

}  // namespace cpu_simd
}  // namespace sb
