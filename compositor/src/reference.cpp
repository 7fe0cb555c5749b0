// The float64 reference compositor and error metrics.
#include "tilewire/compositor/reference.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace tw::compositor {

std::vector<double> to_double(PixelFormat f, const void* pixels, std::size_t n) {
  std::vector<double> out(4 * n);
  for (std::size_t i = 0; i < 4 * n; ++i) {
    switch (f) {
      case PixelFormat::rgba8:
        out[i] = static_cast<const std::uint8_t*>(pixels)[i] / 255.0;
        break;
      case PixelFormat::rgba16:
        out[i] = static_cast<const std::uint16_t*>(pixels)[i] / 65535.0;
        break;
      case PixelFormat::rgba32f:
        out[i] = static_cast<const float*>(pixels)[i];
        break;
      case PixelFormat::rgb8_z24:  // a wire format, never a reference's input (pixel.hpp)
        out[i] = 0;
        break;
    }
  }
  return out;
}

void reference_composite(Operator op, double* d, const double* s, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i, d += 4, s += 4) {
    const double sa = s[3], da = d[3];
    for (int c = 0; c < 4; ++c) {
      switch (op) {
        case Operator::over:
          d[c] = std::min(1.0, s[c] + d[c] * (1.0 - sa));
          break;
        case Operator::under:
          d[c] = std::min(1.0, d[c] + s[c] * (1.0 - da));
          break;
        case Operator::max:
          d[c] = std::max(d[c], s[c]);
          break;
        case Operator::add:
          d[c] = std::min(1.0, d[c] + s[c]);
          break;
        case Operator::depth:
          break;  // needs depth planes: tested on the kernels directly
      }
    }
  }
}

ErrorStats compare(PixelFormat f, const void* result, const double* ref, std::size_t n) {
  const std::vector<double> got = to_double(f, result, n);
  ErrorStats e;
  double sum = 0, sq = 0;
  for (std::size_t i = 0; i < 4 * n; ++i) {
    const double err = std::abs(got[i] - ref[i]);
    e.max_lsb = std::max(e.max_lsb, err * 255.0);
    sum += err * 255.0;
    sq += err * err;
  }
  const double count = static_cast<double>(4 * std::max<std::size_t>(n, 1));
  e.mean_lsb = sum / count;
  e.psnr_db = sq == 0 ? std::numeric_limits<double>::infinity() : 10.0 * std::log10(count / sq);
  return e;
}

}  // namespace tw::compositor
