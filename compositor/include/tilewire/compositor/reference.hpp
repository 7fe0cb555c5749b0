// The float64 reference compositor, which defines correctness, and the error
// metrics the kernels are judged by (8-bit LSB and PSNR against it).
#pragma once

#include <cstddef>
#include <vector>

#include "tilewire/compositor/pixel.hpp"

namespace tw::compositor {

// Pixels of any format as premultiplied doubles in [0, 1] (4 per pixel).
std::vector<double> to_double(PixelFormat f, const void* pixels, std::size_t n);

// Reference operators on doubles, same argument order as the kernels
// (dst = dst OP src). add clamps at 1 like the integer kernels saturate.
void reference_composite(Operator op, double* dst, const double* src, std::size_t n);

struct ErrorStats {
  double max_lsb = 0;   // largest channel error, in units of 1/255
  double mean_lsb = 0;  // mean channel error, in units of 1/255
  double psnr_db = 0;   // 10 log10(1 / MSE) on [0, 1] channels; +inf when exact
};
ErrorStats compare(PixelFormat f, const void* result, const double* reference, std::size_t n);

}  // namespace tw::compositor
