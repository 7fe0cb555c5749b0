// User-defined compositing operators: a renderer's own rule (maximum-intensity
// projection that keeps the depth of the maximum, front to back through a
// transfer function, ...) that the pipeline composites with exactly as with
// a built-in operator (docs/ARCHITECTURE.md, "The nouns").
//
// The pipeline relies on one property it cannot check: background (all-zero
// colour, depth +inf) is the operator's identity, op(x, background) ==
// op(background, x) == x. Where a rank has no pixels its stage passes
// upstream's rows on untouched, a source declares only its active pixels
// and an all-background packet travels as a header alone.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tilewire/compositor/pixel.hpp"

namespace tw::compositor {

// One span to composite: out = op(dst, src) over n pixels of `format`. dst is
// the partial composite arriving from upstream (background at a tile's
// head), src this rank's own pixels; out aliases neither. The depth planes
// are there when the operator uses depth, else null.
struct UserSpan {
  PixelFormat format = PixelFormat::rgba8;
  void* out = nullptr;
  float* out_depth = nullptr;
  const void* dst = nullptr;
  const float* dst_depth = nullptr;
  const void* src = nullptr;
  const float* src_depth = nullptr;
  std::size_t n = 0;
};

// Runs on the pipeline's compositing threads, several spans at once: it must
// be thread-safe, and it must not throw (it runs on the hot path).
using SpanKernel = std::function<void(const UserSpan&)>;

// Which side of a non-commutative operator is nearer the viewer.
enum class UserOrder : std::uint8_t {
  front_to_back,  // stages run nearest first: dst is in front of src
  back_to_front,  // stages run farthest first: dst is behind src
};

struct UserOperator {
  // What the ranks compare: every rank must register the same name, formats
  // and properties, or the pipeline names the one that differs at its
  // construction, before any pixel moves. 1-47 printable characters.
  std::string name;
  std::vector<PixelFormat> formats;  // those the kernel accepts (not rgb8_z24)
  // op(a, b) == op(b, a) for all a, b: a tile's stages then run in rank
  // order, with no regard to layers (they need not be given, and the chains
  // do not change as the view turns); `order` is not used.
  bool commutative = false;
  UserOrder order = UserOrder::front_to_back;
  // Depth planes travel beside the colour and reach the kernel (as with
  // Operator::depth); a pixel with finite depth is active whatever its colour.
  bool uses_depth = false;
  SpanKernel kernel;

  bool accepts(PixelFormat f) const noexcept;
  // "" or what is wrong with it, naming it.
  std::string check() const;
  // Name and properties in one line, the same on every rank that registered
  // the same operator: "mip_depth (rgba8, rgba32f; commutative; depth)".
  std::string describe() const;
};

// One pixel as a per-pixel functor sees it: premultiplied colour (R, G, B, A)
// and depth (+inf where the operator does not use depth).
template <typename T>
struct UserPixel {
  T c[4];
  float depth;
};

template <typename T>
constexpr PixelFormat format_of() noexcept;
template <>
constexpr PixelFormat format_of<std::uint8_t>() noexcept {
  return PixelFormat::rgba8;
}
template <>
constexpr PixelFormat format_of<std::uint16_t>() noexcept {
  return PixelFormat::rgba16;
}
template <>
constexpr PixelFormat format_of<float>() noexcept {
  return PixelFormat::rgba32f;
}

// A span kernel from a per-pixel functor `UserPixel<T> f(const UserPixel<T>&
// dst, const UserPixel<T>& src)` for the one format whose channel type is T
// (register formats = {format_of<T>()}). Inlined into the loop: a functor
// costs what its body costs.
template <typename T, typename F>
SpanKernel per_pixel(F f) {
  return [f](const UserSpan& s) {
    const auto* d = static_cast<const T*>(s.dst);
    const auto* x = static_cast<const T*>(s.src);
    auto* o = static_cast<T*>(s.out);
    for (std::size_t i = 0; i < s.n; ++i) {
      const UserPixel<T> a{{d[4 * i], d[4 * i + 1], d[4 * i + 2], d[4 * i + 3]},
                           s.dst_depth != nullptr ? s.dst_depth[i] : INFINITY};
      const UserPixel<T> b{{x[4 * i], x[4 * i + 1], x[4 * i + 2], x[4 * i + 3]},
                           s.src_depth != nullptr ? s.src_depth[i] : INFINITY};
      const UserPixel<T> r = f(a, b);
      for (int c = 0; c < 4; ++c)
        o[4 * i + static_cast<std::size_t>(c)] = r.c[c];
      if (s.out_depth != nullptr) s.out_depth[i] = r.depth;
    }
  };
}

}  // namespace tw::compositor
