// FlushDenormals: the RGBA32F arithmetic kernels run with denormals off.
//
// A float below 2^-126 (1.2e-38) is invisible at any output precision, but
// x86 cores take a microcode assist on many operations that read or produce
// one: over on denormal RGBA32F input ran 1.36x slower than on normal input
// at 1280x1024 and 1.6x in cache (compositor_bench, BM_over_rgba32f). So the
// kernels set FTZ and DAZ for the length of one call and restore the
// caller's MXCSR: denormal inputs count as zero, denormal results become
// zero, the same in the SIMD body and the scalar tail.
#pragma once

#if defined(__SSE__)
#include <xmmintrin.h>
#endif

namespace tw::compositor::detail {

class FlushDenormals {
 public:
#if defined(__SSE__)
  FlushDenormals() noexcept : saved_(_mm_getcsr()) {
    _mm_setcsr(saved_ | kFlushToZero | kDenormalsAreZero);
  }
  ~FlushDenormals() {
    _mm_setcsr(saved_);
  }
#endif
  FlushDenormals(const FlushDenormals&) = delete;
  FlushDenormals& operator=(const FlushDenormals&) = delete;

 private:
#if defined(__SSE__)
  static constexpr unsigned kFlushToZero = 1U << 15;      // MXCSR.FZ
  static constexpr unsigned kDenormalsAreZero = 1U << 6;  // MXCSR.DAZ
  unsigned saved_;
#endif
};

}  // namespace tw::compositor::detail
