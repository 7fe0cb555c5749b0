// Compositor throughput (Google Benchmark): every kernel and format in L1
// (32x32: the instruction-throughput bound), in L2 (one 256x256 tile) and out
// of cache (1280x1024 and 3840x2160 frames), with
// pixman's PIXMAN_OP_OVER on a8r8g8b8, memcpy, a STREAM-like triad and the
// auto-vectorised scalar loop in the same binary and run. Counters: Mpx/s and
// GB/s of the bytes each kernel must move per pixel.
#include <benchmark/benchmark.h>

#include <cstring>
#include <random>
#include <vector>

#include "tilewire/compositor/detail/kernels.hpp"
#include "tilewire/compositor/simd.hpp"
#ifdef TW_HAVE_PIXMAN
#include <pixman.h>
#endif

namespace tw::bench {
void over_rgba8_autovec(std::uint8_t* d, const std::uint8_t* s, std::size_t n);
void triad(float* a, const float* b, const float* c, float k, std::size_t n);
void triad_inplace(float* a, const float* b, float k, std::size_t n);
}  // namespace tw::bench

namespace {

using namespace tw::compositor;

template <typename T>
std::vector<T> premultiplied(std::size_t pixels, unsigned seed, double max) {
  std::mt19937 rng(seed);
  std::vector<T> v(4 * pixels);
  for (std::size_t i = 0; i < pixels; ++i) {
    const double a = (rng() % 1000) / 999.0;
    for (int c = 0; c < 3; ++c)
      v[4 * i + c] = static_cast<T>(a * (rng() % 1000) / 999.0 * max);
    v[4 * i + 3] = static_cast<T>(a * max);
  }
  return v;
}

void counters(benchmark::State& st, std::size_t pixels, double bytes_per_pixel) {
  const double px = static_cast<double>(pixels) * static_cast<double>(st.iterations());
  st.counters["Mpx/s"] = benchmark::Counter(px / 1e6, benchmark::Counter::kIsRate);
  st.counters["GB/s"] = benchmark::Counter(px * bytes_per_pixel / 1e9, benchmark::Counter::kIsRate);
}

std::size_t pixels_of(const benchmark::State& st) {
  return static_cast<std::size_t>(st.range(0) * st.range(1));
}

using Rgba8Kernel = void (*)(std::uint8_t*, const std::uint8_t*, std::size_t, KernelLevel) noexcept;

void BM_rgba8(benchmark::State& st, Rgba8Kernel kernel, KernelLevel level) {
  const std::size_t n = pixels_of(st);
  auto s = premultiplied<std::uint8_t>(n, 1, 255);
  auto d = premultiplied<std::uint8_t>(n, 2, 255);
  // under in place would drift towards an opaque destination (then
  // skipped): it runs out of place, as a stage runs it, into a third buffer.
  std::vector<std::uint8_t> o(kernel == &under_rgba8 ? d.size() : 0);
  for (auto _ : st) {
    if (!o.empty())
      under_rgba8_to(o.data(), d.data(), s.data(), n, level);
    else
      kernel(d.data(), s.data(), n, level);
    benchmark::DoNotOptimize(d.data());
    benchmark::DoNotOptimize(o.data());
  }
  counters(st, n, 12);
  st.SetLabel(std::string(kernel_level_name(level)));
}

// Front-to-back under onto an opaque destination: every pixel is skipped
// (early termination); the rate shows what the skip saves.
void BM_under_rgba8_opaque_dst(benchmark::State& st) {
  const std::size_t n = pixels_of(st);
  auto s = premultiplied<std::uint8_t>(n, 1, 255);
  std::vector<std::uint8_t> d(4 * n, 255);
  for (auto _ : st) {
    under_rgba8(d.data(), s.data(), n);
    benchmark::DoNotOptimize(d.data());
  }
  counters(st, n, 4);  // only dst is read
}

void BM_over_rgba16(benchmark::State& st) {
  const std::size_t n = pixels_of(st);
  auto s = premultiplied<std::uint16_t>(n, 1, 65535);
  auto d = premultiplied<std::uint16_t>(n, 2, 65535);
  for (auto _ : st) {
    over_rgba16(d.data(), s.data(), n);
    benchmark::DoNotOptimize(d.data());
  }
  counters(st, n, 24);
}

// Mixed precision's stage kernel: an RGBA16 partial composite and this
// rank's RGBA8 pixels into a third buffer (the outgoing packet), widened and
// composited in one pass: 8 + 4 read, 8 written per pixel.
using FusedKernel = void (*)(std::uint16_t*, const std::uint16_t*, const std::uint8_t*,
                             std::size_t) noexcept;
void BM_rgba16_from8(benchmark::State& st, FusedKernel kernel) {
  const std::size_t n = pixels_of(st);
  auto s = premultiplied<std::uint8_t>(n, 1, 255);
  auto d = premultiplied<std::uint16_t>(n, 2, 65535);
  std::vector<std::uint16_t> out(4 * n);
  for (auto _ : st) {
    kernel(out.data(), d.data(), s.data(), n);
    benchmark::DoNotOptimize(out.data());
  }
  counters(st, n, 20);
}

void BM_over_rgba32f(benchmark::State& st, bool denormal) {
  const std::size_t n = pixels_of(st);
  auto s = premultiplied<float>(n, 1, 1.0);
  auto d = premultiplied<float>(n, 2, 1.0);
  if (denormal) {
    for (auto& v : s)
      v *= 1e-39F;  // below FLT_MIN: denormal inputs
    for (auto& v : d)
      v *= 1e-39F;
  }
  for (auto _ : st) {
    over_rgba32f(d.data(), s.data(), n);
    benchmark::DoNotOptimize(d.data());
  }
  counters(st, n, 48);
  st.SetLabel(denormal ? "denormal inputs" : "normal inputs");
}

// Out of place, as the stage runs it: upstream and this rank's pixels into
// the outgoing packet, nothing to restore between runs.
void BM_depth_rgba8(benchmark::State& st) {
  const std::size_t n = pixels_of(st);
  auto s = premultiplied<std::uint8_t>(n, 1, 255);
  auto d = premultiplied<std::uint8_t>(n, 2, 255);
  std::vector<std::uint8_t> o(4 * n);
  std::mt19937 rng(5);
  std::vector<float> sz(n), dz(n), oz(n);
  for (auto& z : sz)
    z = static_cast<float>(rng() % 1000);
  for (auto& z : dz)
    z = static_cast<float>(rng() % 1000);
  for (auto _ : st) {
    depth_rgba8_to(o.data(), oz.data(), d.data(), dz.data(), s.data(), sz.data(), n);
    benchmark::DoNotOptimize(o.data());
  }
  counters(st, n, 24);  // colour 4+4+4, depth 4+4+4
}

void BM_autovec_over_rgba8(benchmark::State& st) {
  const std::size_t n = pixels_of(st);
  auto s = premultiplied<std::uint8_t>(n, 1, 255);
  auto d = premultiplied<std::uint8_t>(n, 2, 255);
  // Same bits as the library's kernel, or the comparison means nothing.
  auto check = d;
  tw::bench::over_rgba8_autovec(check.data(), s.data(), n);
  auto want = d;
  over_rgba8(want.data(), s.data(), n);
  if (check != want) {
    st.SkipWithError("the auto-vectorised loop differs from over_rgba8");
    return;
  }
  for (auto _ : st) {
    tw::bench::over_rgba8_autovec(d.data(), s.data(), n);
    benchmark::DoNotOptimize(d.data());
  }
  counters(st, n, 12);
  st.SetLabel("plain loop, -O3 -march=native, bit-identical to over_rgba8");
}

void BM_memcpy(benchmark::State& st) {
  const std::size_t n = pixels_of(st);
  std::vector<std::uint8_t> a(4 * n, 1), b(4 * n, 2);
  for (auto _ : st) {
    std::memcpy(a.data(), b.data(), 4 * n);
    benchmark::DoNotOptimize(a.data());
  }
  counters(st, n, 8);
}

// The triad over the working set of a kernel that moves `bytes_per_pixel`
// (12: RGBA8 two reads and a write; 20: depth; 24: RGBA16; 48: RGBA32F), so
// each kernel is held against the bandwidth of its own footprint in the
// cache hierarchy (a 1280x1024 RGBA16 frame is 31 MB, twice the RGBA8 one).
void BM_triad(benchmark::State& st, std::size_t bytes_per_pixel) {
  const std::size_t px = pixels_of(st);
  const std::size_t n = px * bytes_per_pixel / 12;  // floats per array
  std::vector<float> a(n), b(n, 1.0F), c(n, 2.0F);
  for (auto _ : st) {
    tw::bench::triad(a.data(), b.data(), c.data(), 0.5F, n);
    benchmark::DoNotOptimize(a.data());
  }
  counters(st, px, static_cast<double>(bytes_per_pixel));
}

// The honest floor of an in-place kernel: a += k * b over the same bytes a
// pixel (read a, read b, write a; no write-allocate, a is read anyway).
void BM_triad_inplace(benchmark::State& st, std::size_t bytes_per_pixel) {
  const std::size_t px = pixels_of(st);
  const std::size_t n = px * bytes_per_pixel / 12;  // floats per array
  std::vector<float> a(n, 0.0F), b(n, 1.0F);
  for (auto _ : st) {
    tw::bench::triad_inplace(a.data(), b.data(), 0.5F, n);
    benchmark::DoNotOptimize(a.data());
  }
  counters(st, px, static_cast<double>(bytes_per_pixel));
}

#ifdef TW_HAVE_PIXMAN
void BM_pixman_over(benchmark::State& st) {
  const int w = static_cast<int>(st.range(0)), h = static_cast<int>(st.range(1));
  const std::size_t n = pixels_of(st);
  auto s = premultiplied<std::uint8_t>(n, 1, 255);
  auto d = premultiplied<std::uint8_t>(n, 2, 255);
  pixman_image_t* src = pixman_image_create_bits(PIXMAN_a8r8g8b8, w, h,
                                                 reinterpret_cast<std::uint32_t*>(s.data()), w * 4);
  pixman_image_t* dst = pixman_image_create_bits(PIXMAN_a8r8g8b8, w, h,
                                                 reinterpret_cast<std::uint32_t*>(d.data()), w * 4);
  for (auto _ : st) {
    pixman_image_composite32(PIXMAN_OP_OVER, src, nullptr, dst, 0, 0, 0, 0, 0, 0, w, h);
    benchmark::DoNotOptimize(d.data());
  }
  pixman_image_unref(src);
  pixman_image_unref(dst);
  counters(st, n, 12);
}
#endif

// 32x32: every byte in L1, so the rate is the kernel's instruction-throughput
// bound (what it would run at if memory were free); 256x256: a tile in L2;
// then frames out of cache, to read against the in-place triad.
void sizes(benchmark::internal::Benchmark* b) {
  b->Args({32, 32})
      ->Args({256, 256})
      ->Args({1280, 1024})
      ->Args({3840, 2160})
      ->ArgNames({"w", "h"})
      ->Unit(benchmark::kMicrosecond);
}

BENCHMARK_CAPTURE(BM_rgba8, over_scalar, over_rgba8, KernelLevel::scalar)->Apply(sizes);
BENCHMARK_CAPTURE(BM_rgba8, over_avx2, over_rgba8, KernelLevel::avx2)->Apply(sizes);
BENCHMARK_CAPTURE(BM_rgba8, over_best, over_rgba8, KernelLevel::best)->Apply(sizes);
BENCHMARK_CAPTURE(BM_rgba8, under_best, under_rgba8, KernelLevel::best)->Apply(sizes);
BENCHMARK_CAPTURE(BM_rgba8, max_best, max_rgba8, KernelLevel::best)->Apply(sizes);
BENCHMARK_CAPTURE(BM_rgba8, add_best, add_rgba8, KernelLevel::best)->Apply(sizes);
BENCHMARK(BM_under_rgba8_opaque_dst)->Apply(sizes);
BENCHMARK(BM_depth_rgba8)->Apply(sizes);
BENCHMARK(BM_over_rgba16)->Apply(sizes);
BENCHMARK_CAPTURE(BM_rgba16_from8, over, over_rgba16_from8_to)->Apply(sizes);
BENCHMARK_CAPTURE(BM_rgba16_from8, under, under_rgba16_from8_to)->Apply(sizes);
BENCHMARK_CAPTURE(BM_over_rgba32f, normal, false)->Apply(sizes);
BENCHMARK_CAPTURE(BM_over_rgba32f, denormal, true)->Apply(sizes);
BENCHMARK(BM_autovec_over_rgba8)->Apply(sizes);
BENCHMARK(BM_memcpy)->Apply(sizes);
BENCHMARK_CAPTURE(BM_triad, rgba8_12B, 12)->Apply(sizes);
BENCHMARK_CAPTURE(BM_triad, depth_20B, 20)->Apply(sizes);
BENCHMARK_CAPTURE(BM_triad, rgba16_24B, 24)->Apply(sizes);
BENCHMARK_CAPTURE(BM_triad, rgba32f_48B, 48)->Apply(sizes);
BENCHMARK_CAPTURE(BM_triad_inplace, rgba8_12B, 12)->Apply(sizes);
BENCHMARK_CAPTURE(BM_triad_inplace, depth_20B, 20)->Apply(sizes);
BENCHMARK_CAPTURE(BM_triad_inplace, rgba16_24B, 24)->Apply(sizes);
BENCHMARK_CAPTURE(BM_triad_inplace, rgba32f_48B, 48)->Apply(sizes);
#ifdef TW_HAVE_PIXMAN
BENCHMARK(BM_pixman_over)->Apply(sizes);
#endif

}  // namespace

int main(int argc, char** argv) {
  benchmark::AddCustomContext("tilewire.kernel_level",
                              std::string(kernel_level_name(best_kernel_level())));
  benchmark::AddCustomContext("tilewire.cpu_simd", cpu_simd_level());
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
