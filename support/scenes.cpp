// Scene layers and their float64 reference (see scenes.hpp).
#include "scenes.hpp"

#include <cmath>
#include <limits>
#include <random>

namespace tw::support {

std::string_view scene_name(Scene s) noexcept {
  static constexpr std::string_view kNames[] = {"random", "alternating", "saturated", "gaps",
                                                "thin",   "depth_ties",  "depth_nan", "denormal"};
  return kNames[static_cast<int>(s)];
}

bool scene_is_depth(Scene s) noexcept {
  return s == Scene::depth_ties || s == Scene::depth_nan;
}

compositor::PixelFormat scene_format(Scene s) noexcept {
  return s == Scene::denormal ? compositor::PixelFormat::rgba32f : compositor::PixelFormat::rgba8;
}

SceneLayer scene_layer(Scene s, int rank, int width, int height) {
  static constexpr int kAlternating[] = {255, 1, 254, 0};
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  std::mt19937 rng(1237U + 7919U * static_cast<unsigned>(rank));
  SceneLayer l;
  if (s == Scene::denormal) {
    l.rgba32f.resize(4 * n);
    for (std::size_t i = 0; i < n; ++i) {
      const float a = static_cast<float>(rng() % 1001) / 1000.0F;
      const float scale = rng() % 2 == 0 ? 1e-39F : 1.0F;  // 1e-39 < FLT_MIN: denormal
      for (int c = 0; c < 3; ++c)
        l.rgba32f[4 * i + c] = a * static_cast<float>(rng() % 1001) / 1000.0F * scale;
      l.rgba32f[4 * i + 3] = a * scale;
    }
    return l;
  }
  l.rgba8.resize(4 * n);
  if (scene_is_depth(s)) l.depth.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    int a = 255;
    switch (s) {
      case Scene::random: {
        const unsigned r = rng() % 8;
        a = r == 0 ? 0 : r == 1 ? 1 : r == 2 ? 254 : r == 3 ? 255 : static_cast<int>(rng() % 256);
        break;
      }
      case Scene::alternating:
        a = kAlternating[rank % 4];
        break;
      case Scene::saturated:
        a = static_cast<int>(rng() % 256);
        break;
      case Scene::gaps:
        a = rank % 2 == 0 ? 0 : 255;
        break;
      case Scene::thin:
        a = 1 + static_cast<int>(rng() % 3);
        break;
      default:  // depth scenes: opaque surfaces
        break;
    }
    for (int c = 0; c < 3; ++c)
      l.rgba8[4 * i + c] = static_cast<std::uint8_t>(
          s == Scene::saturated || a == 0 ? a : static_cast<int>(rng() % (a + 1U)));
    l.rgba8[4 * i + 3] = static_cast<std::uint8_t>(a);
    if (s == Scene::depth_ties) {
      l.depth[i] = static_cast<float>(rng() % 4) * 0.25F;
    } else if (s == Scene::depth_nan) {
      static constexpr float kSpecial[] = {std::numeric_limits<float>::quiet_NaN(),
                                           std::numeric_limits<float>::infinity(),
                                           -std::numeric_limits<float>::infinity(), 0.5F};
      const unsigned k = rng() % 6;
      l.depth[i] = k < 4 ? kSpecial[k] : static_cast<float>(rng() % 1000) / 1000.0F;
    }
  }
  return l;
}

Reference scene_reference(Scene s, const std::vector<SceneLayer>& layers, std::size_t pixels) {
  Reference ref;
  ref.rgba.assign(4 * pixels, 0.0);
  const bool depth = scene_is_depth(s);
  if (depth) ref.depth.assign(pixels, std::numeric_limits<float>::infinity());
  const auto value = [&](const SceneLayer& l, std::size_t v) {
    return l.rgba8.empty() ? static_cast<double>(l.rgba32f[v]) : l.rgba8[v] / 255.0;
  };
  for (std::size_t i = 0; i < pixels; ++i) {
    double* acc = &ref.rgba[4 * i];
    for (std::size_t r = layers.size(); r-- > 0;) {  // front (largest layer) to back
      const SceneLayer& l = layers[r];
      if (depth) {
        const float z = l.depth[i];
        if (z < ref.depth[i]) {  // false for NaN; +inf never beats the background
          ref.depth[i] = z;
          for (int c = 0; c < 4; ++c)
            acc[c] = value(l, 4 * i + static_cast<std::size_t>(c));
        }
        continue;
      }
      const double behind = 1.0 - acc[3];
      for (int c = 0; c < 4; ++c)
        acc[c] += behind * value(l, 4 * i + static_cast<std::size_t>(c));
    }
  }
  return ref;
}

}  // namespace tw::support
