// Which kernel level runs: the CPU's flags, the AMD exception and
// TW_KERNEL_LEVEL; the names of levels.
#include <cstdio>
#include <exception>
#include <string>
#include <string_view>

#include "tilewire/compositor/kernels.hpp"
#include "tilewire/core/knobs.hpp"

namespace tw::compositor {

// The widest level the CPU has, except that AMD cores (Zen 4 runs 512-bit
// operations as two 256-bit halves) get AVX2: AVX-512BW measured slower out
// of cache on this project's EPYC host (docs/PERFORMANCE.md). TW_KERNEL_LEVEL
// (scalar, avx2, avx512bw) overrides, down to what the CPU supports.
namespace {
KernelLevel level_for(std::string_view want) noexcept {
  __builtin_cpu_init();
  const bool avx512 = __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512f");
  const bool avx2 = __builtin_cpu_supports("avx2");
  if (want == "scalar") return KernelLevel::scalar;
  if (want == "avx2") return avx2 ? KernelLevel::avx2 : KernelLevel::scalar;
  if (want == "avx512bw" && avx512) return KernelLevel::avx512bw;
  if (avx512 && (want == "avx512bw" || !__builtin_cpu_is("amd"))) return KernelLevel::avx512bw;
  if (avx2) return KernelLevel::avx2;
  return KernelLevel::scalar;
}
}  // namespace

KernelLevel configured_kernel_level() {
  return level_for(core::knob_text_or("TW_KERNEL_LEVEL", ""));
}

KernelLevel best_kernel_level() noexcept {
  static const KernelLevel level = [] {
    try {
      return configured_kernel_level();
    } catch (const std::exception& e) {
      // A kernel cannot throw: say so once and run the CPU's own choice.
      // Setup paths call configured_kernel_level() first and fail there.
      std::fprintf(stderr, "tilewire: %s; the kernels use the CPU's best level\n", e.what());
      return level_for("");
    }
  }();
  return level;
}

std::string_view kernel_level_name(KernelLevel l) noexcept {
  switch (l) {
    case KernelLevel::scalar:
      return "scalar";
    case KernelLevel::avx2:
      return "avx2";
    case KernelLevel::avx512bw:
      return "avx512bw";
    case KernelLevel::best:
      return kernel_level_name(best_kernel_level());
  }
  return "?";
}

}  // namespace tw::compositor
