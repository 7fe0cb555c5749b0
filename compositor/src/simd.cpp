// SIMD level reporting: Highway's dispatch target and the CPU's own flags.
#include "tilewire/compositor/simd.hpp"

#include <hwy/targets.h>

namespace tw::compositor {

std::string simd_level() {
  // Highway orders targets best first (lower bit = better).
  const std::vector<std::int64_t> usable = hwy::SupportedAndGeneratedTargets();
  return usable.empty() ? std::string(hwy::TargetName(HWY_STATIC_TARGET))
                        : hwy::TargetName(usable.front());
}

std::vector<std::string> simd_targets_compiled() {
  std::vector<std::string> out;
  for (std::int64_t bits = HWY_TARGETS; bits != 0; bits &= bits - 1) {
    out.emplace_back(hwy::TargetName(bits & -bits));
  }
  return out;
}

std::string cpu_simd_level() {
  __builtin_cpu_init();
  if (__builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512vl") &&
      __builtin_cpu_supports("avx512dq")) {
    return "avx512bw";
  }
  if (__builtin_cpu_supports("avx2")) return "avx2";
  if (__builtin_cpu_supports("sse4.2")) return "sse4.2";
  return "none";
}

}  // namespace tw::compositor
