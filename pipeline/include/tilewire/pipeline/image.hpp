// Images in and out of the pipeline: the one a rank hands in (a view of the
// renderer's memory) and the framebuffer a display rank gets back.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "tilewire/compositor/pixel.hpp"
#include "tilewire/routing/layout.hpp"

namespace tw::pipeline {

// The frame API speaks in the routing layer's nouns (a display's rectangle,
// a layout); they are the same types, named here for the renderer's ease.
using routing::Display;
using routing::Layout;
using routing::Rect;
using routing::Source;

// A rendered, premultiplied image placed on the VDS at (x, y, layer). Not
// owned: it must stay valid during the composite call.
struct SourceImage {
  compositor::PixelFormat format = compositor::PixelFormat::rgba8;
  std::int32_t width = 0, height = 0;
  std::size_t stride = 0;        // bytes between rows; 0: width * bytes per pixel
  const void* color = nullptr;   // height rows of width pixels
  const float* depth = nullptr;  // width * height, dense; Operator::depth only
  std::int32_t x = 0, y = 0;     // VDS position of the upper-left corner
  std::int32_t layer = 0;        // stacking height: larger is nearer the viewer

  std::size_t row_bytes() const noexcept {
    return stride != 0 ? stride
                       : static_cast<std::size_t>(width) * compositor::bytes_per_pixel(format);
  }
};

// The composited pixels of one display (its rectangle of the VDS), row-major,
// rows packed. Background is all-zero colour and +inf depth.
struct Framebuffer {
  compositor::PixelFormat format = compositor::PixelFormat::rgba8;
  Rect rect;                 // the display's part of the VDS
  std::int32_t display = 0;  // index in the layout's display list
  std::vector<std::byte> color;
  std::vector<float> depth;  // empty unless Operator::depth

  std::size_t stride() const noexcept {
    return static_cast<std::size_t>(rect.w) * compositor::bytes_per_pixel(format);
  }
  void reset(compositor::PixelFormat f, const Rect& r, std::int32_t index, bool with_depth);
  void clear() noexcept;  // back to background
};

}  // namespace tw::pipeline
