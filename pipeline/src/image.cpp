// Framebuffer storage.
#include <cmath>

#include "tilewire/pipeline/image.hpp"

namespace tw::pipeline {

void Framebuffer::reset(compositor::PixelFormat f, const Rect& r, std::int32_t index,
                        bool with_depth) {
  format = f;
  rect = r;
  display = index;
  color.resize(static_cast<std::size_t>(r.area()) * compositor::bytes_per_pixel(f));
  depth.resize(with_depth ? static_cast<std::size_t>(r.area()) : 0);
  clear();
}

void Framebuffer::clear() noexcept {
  std::fill(color.begin(), color.end(), std::byte{0});
  std::fill(depth.begin(), depth.end(), INFINITY);
}

}  // namespace tw::pipeline
