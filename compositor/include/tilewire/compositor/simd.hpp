// Which SIMD level the compositing kernels dispatch to on this CPU.
#pragma once

#include <string>
#include <vector>

namespace tw::compositor {

// Highway target the run-time dispatch picks ("AVX3" = AVX-512BW/DQ/VL,
// "AVX2", "SSE4", "EMU128" = scalar), and every target the binary carries.
std::string simd_level();
std::vector<std::string> simd_targets_compiled();
// What the CPU itself reports (cpuid), independent of Highway: "avx512bw",
// "avx2", "sse4.2" or "none". Used to check simd_level() against the truth.
std::string cpu_simd_level();

}  // namespace tw::compositor
