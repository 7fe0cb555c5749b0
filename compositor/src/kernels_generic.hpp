// The portable kernel loops (kernels_generic.cpp): the fallback of the AVX2
// kernels in kernels_rgba8.cpp and kernels_wide_avx2.cpp and the tail of their
// vector loops. Internal to the compositor library.
#pragma once

#include <cstddef>
#include <cstdint>

namespace tw::compositor {

void over_rgba16_generic(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept;
void under_rgba16_generic(std::uint16_t* d, const std::uint16_t* s, std::size_t n) noexcept;
void over_rgba32f_generic(float* d, const float* s, std::size_t n) noexcept;
void under_rgba32f_generic(float* d, const float* s, std::size_t n) noexcept;
void depth_rgba8_to_generic(std::uint8_t* o, float* oz, const std::uint8_t* d, const float* dz,
                            const std::uint8_t* s, const float* sz, std::size_t n) noexcept;
void depth_rgba8_generic(std::uint8_t* d, float* dz, const std::uint8_t* s, const float* sz,
                         std::size_t n) noexcept;
void depth_rgba16_generic(std::uint16_t* d, float* dz, const std::uint16_t* s, const float* sz,
                          std::size_t n) noexcept;
void depth_rgba32f_generic(float* d, float* dz, const float* s, const float* sz,
                           std::size_t n) noexcept;

}  // namespace tw::compositor
