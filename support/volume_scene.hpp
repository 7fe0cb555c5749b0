// The demo's scene (tw-demo, the relay codec benchmark): a synthetic volume
// cut into one brick per rank, ray-cast by an orthographic orbiting camera.
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace tw::support {

struct Vec3 {
  double x = 0, y = 0, z = 0;
};

// Orthographic camera orbiting the volume [-1, 1]^3 about the vertical axis.
struct Camera {
  Vec3 dir, u, v;    // view direction (into the scene), screen right, screen up
  double scale = 1;  // pixels per world unit
  int width = 0, height = 0;
  static Camera orbit(double azimuth_deg, double elevation_deg, int width, int height);
  // Ray origin for the centre of pixel (px, py) of the VDS; rays run along dir.
  Vec3 origin(double px, double py) const;
};

// A box of the volume rendered by one rank, with the voxels it samples
// (one voxel of overlap on each side, so neighbours interpolate the same).
struct Brick {
  Vec3 lo, hi;                   // world extent
  std::array<int, 3> v0{}, n{};  // first voxel and voxel count (with overlap)
  std::vector<float> density;    // n[0] * n[1] * n[2], x fastest
  // Empty-space skipping: the largest density each block of kCell^3 voxels
  // can interpolate to (its voxels and the next one on each axis), x fastest.
  static constexpr int kCell = 4;
  std::array<int, 3> cells{};
  std::vector<float> cell_max;
};

// Splits `ranks` into a grid of bricks as close to cubic as it can.
std::array<int, 3> brick_grid(int ranks);
// The brick of `rank`, its voxels evaluated from the synthetic field over a
// `voxels`^3 grid.
Brick make_brick(int rank, int ranks, int voxels);
Vec3 brick_center(int rank, int ranks);

struct Footprint {
  int x = 0, y = 0, w = 0, h = 0;  // VDS pixels (clamped to the VDS)
};
Footprint footprint(const Brick& b, const Camera& c);
// The same for any rank's brick, from its box alone (no voxels): what every
// rank can compute for every other under the frame's camera.
Footprint footprint(int rank, int ranks, const Camera& c);
// Every rank's layer under the camera (nearer bricks on top: larger layer),
// by rank.
std::vector<int> view_layers(int ranks, const Camera& c);

enum class Mode { volume, iso };

// Renders the brick into a premultiplied float RGBA image of its footprint;
// iso mode also writes depth (ray parameter of the first hit, +inf: none).
// Samples lie at t = k * step on every ray, so bricks split each ray exactly.
// Blocks whose densities cannot reach the first visible (or the iso) value
// are stepped over whole, rays stop once opaque, and the transfer function
// is a table: the same image as sampling every step, at a fraction of it.
void render(const Brick& b, const Camera& c, const Footprint& f, Mode mode, int voxels,
            std::vector<float>& rgba, std::vector<float>& depth);

}  // namespace tw::support
