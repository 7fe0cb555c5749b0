// Scenes for whole frames (tw-accuracy --frame and the pipeline tests):
// every rank's layer of a full-overlap frame, drawn from the rank alone (so
// rank 0 can draw all of them again), and the float64 reference of the
// whole stack, written from the operators' definitions and independent of
// the library's kernels.
#pragma once

#include <cstdint>
#include <string_view>
#include <vector>

#include "tilewire/compositor/pixel.hpp"

namespace tw::support {

enum class Scene : std::uint8_t {
  random,       // alphas with extremes (0, 1, 254, 255) among uniform ones
  alternating,  // whole layers of alpha 255, 1, 254, 0, ...
  saturated,    // colour equal to alpha
  gaps,         // fully transparent layers between opaque ones
  thin,         // alpha 1-3 of 255: a long, nearly transparent chain
  depth_ties,   // opaque surfaces on four depth planes: most pixels tie
  depth_nan,    // depths NaN (no surface), +inf (background), -inf, ties, uniform
  denormal,     // RGBA32F, half the pixels below FLT_MIN (denormal floats)
};
std::string_view scene_name(Scene s) noexcept;
bool scene_is_depth(Scene s) noexcept;
compositor::PixelFormat scene_format(Scene s) noexcept;  // the sources' format

struct SceneLayer {
  std::vector<std::uint8_t> rgba8;  // RGBA8 scenes
  std::vector<float> rgba32f;       // the denormal scene
  std::vector<float> depth;         // depth scenes
  const void* color() const noexcept {
    return rgba8.empty() ? static_cast<const void*>(rgba32f.data()) : rgba8.data();
  }
};
SceneLayer scene_layer(Scene s, int rank, int width, int height);

// The composite of `layers` (rank r at layer r: larger is nearer) per pixel
// in float64 and [0, 1]: front to back, acc += (1 - acc.alpha) * layer, for
// the blending operators; for depth the nearest surface in the pipeline's
// rule (a surface wins only when strictly nearer, NaN never, ties keep the
// nearer layer), its colour and depth.
struct Reference {
  std::vector<double> rgba;  // 4 per pixel
  std::vector<float> depth;  // depth scenes: the winner's depth, +inf for none
};
Reference scene_reference(Scene s, const std::vector<SceneLayer>& layers, std::size_t pixels);

}  // namespace tw::support
