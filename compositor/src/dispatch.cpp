// composite(): the run-time switch from (operator, format) to a kernel.
#include <cstring>

#include "tilewire/compositor/detail/kernels.hpp"

namespace tw::compositor {

void composite(Operator op, PixelFormat f, void* dst, float* dst_depth, const void* src,
               const float* src_depth, std::size_t n) noexcept {
  switch (f) {
    case PixelFormat::rgba8: {
      auto* d = static_cast<std::uint8_t*>(dst);
      const auto* s = static_cast<const std::uint8_t*>(src);
      switch (op) {
        case Operator::over:
          return over_rgba8(d, s, n);
        case Operator::under:
          return under_rgba8(d, s, n);
        case Operator::depth:
          return depth_rgba8(d, dst_depth, s, src_depth, n);
        case Operator::max:
          return max_rgba8(d, s, n);
        case Operator::add:
          return add_rgba8(d, s, n);
      }
      return;
    }
    case PixelFormat::rgba16: {
      auto* d = static_cast<std::uint16_t*>(dst);
      const auto* s = static_cast<const std::uint16_t*>(src);
      switch (op) {
        case Operator::over:
          return over_rgba16(d, s, n);
        case Operator::under:
          return under_rgba16(d, s, n);
        case Operator::depth:
          return depth_rgba16(d, dst_depth, s, src_depth, n);
        case Operator::max:
          return max_rgba16(d, s, n);
        case Operator::add:
          return add_rgba16(d, s, n);
      }
      return;
    }
    case PixelFormat::rgba32f: {
      auto* d = static_cast<float*>(dst);
      const auto* s = static_cast<const float*>(src);
      switch (op) {
        case Operator::over:
          return over_rgba32f(d, s, n);
        case Operator::under:
          return under_rgba32f(d, s, n);
        case Operator::depth:
          return depth_rgba32f(d, dst_depth, s, src_depth, n);
        case Operator::max:
          return max_rgba32f(d, s, n);
        case Operator::add:
          return add_rgba32f(d, s, n);
      }
      return;
    }
    case PixelFormat::rgb8_z24:  // a wire format: depth24.hpp has its kernels
      return;
  }
}

void composite_to(Operator op, PixelFormat f, void* out, float* out_depth, const void* dst,
                  const float* dst_depth, const void* src, const float* src_depth,
                  std::size_t n) noexcept {
  if (f == PixelFormat::rgba8 && op != Operator::depth) {
    auto* o = static_cast<std::uint8_t*>(out);
    const auto* d = static_cast<const std::uint8_t*>(dst);
    const auto* s = static_cast<const std::uint8_t*>(src);
    switch (op) {
      case Operator::over:
        return over_rgba8_to(o, d, s, n);
      case Operator::under:
        return under_rgba8_to(o, d, s, n);
      case Operator::max:
        return max_rgba8_to(o, d, s, n);
      default:
        return add_rgba8_to(o, d, s, n);
    }
  }
  if (f == PixelFormat::rgba8 && op == Operator::depth)
    return depth_rgba8_to(static_cast<std::uint8_t*>(out), out_depth,
                          static_cast<const std::uint8_t*>(dst), dst_depth,
                          static_cast<const std::uint8_t*>(src), src_depth, n);
  if (out != dst) std::memcpy(out, dst, n * bytes_per_pixel(f));
  if (op == Operator::depth && out_depth != dst_depth)
    std::memcpy(out_depth, dst_depth, n * sizeof(float));
  composite(op, f, out, out_depth, src, src_depth, n);
}

}  // namespace tw::compositor
