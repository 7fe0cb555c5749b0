// SIMD reporting from the CPU's own flags (cpuid through GCC's builtins).
#include "tilewire/compositor/simd.hpp"

namespace tw::compositor {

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

std::vector<KernelLevel> runnable_kernel_levels() {
  __builtin_cpu_init();
  std::vector<KernelLevel> v{KernelLevel::scalar};
  if (__builtin_cpu_supports("avx2")) v.push_back(KernelLevel::avx2);
  if (__builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512f"))
    v.push_back(KernelLevel::avx512bw);
  return v;
}

}  // namespace tw::compositor
