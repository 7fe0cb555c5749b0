// What SIMD the compositing kernels can use here: the CPU's own flags and the
// kernel levels that run on it (the level chosen is best_kernel_level()).
#pragma once

#include <string>
#include <vector>

#include "tilewire/compositor/kernels.hpp"

namespace tw::compositor {

// What the CPU reports (cpuid): "avx512bw", "avx2", "sse4.2" or "none".
std::string cpu_simd_level();
// Every kernel level this CPU can run, scalar first (tests cover each).
std::vector<KernelLevel> runnable_kernel_levels();

}  // namespace tw::compositor
