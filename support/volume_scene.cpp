// Synthetic field, bricks and the ray caster of tw-demo.
#include "volume_scene.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>

namespace tw::support {
namespace {

Vec3 operator+(Vec3 a, Vec3 b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
Vec3 operator-(Vec3 a, Vec3 b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
Vec3 operator*(double s, Vec3 a) {
  return {s * a.x, s * a.y, s * a.z};
}
double dot(Vec3 a, Vec3 b) {
  return a.x * b.x + a.y * b.y + a.z * b.z;
}
double get(const Vec3& a, int i) {
  return i == 0 ? a.x : (i == 1 ? a.y : a.z);
}

constexpr double kPi = 3.14159265358979323846;
// Eye distance: every ray starts outside the volume's bounding sphere.
constexpr double kEye = 2.0;

// A torus knot of soft tubes around a few blobs: structure at several scales,
// so the composite shows overlap, translucency and occlusion.
double field(double x, double y, double z) {
  double f = 0;
  const double r = std::sqrt(x * x + z * z);
  const double tube = (r - 0.6) * (r - 0.6) + y * y;
  f += 0.9 * std::exp(-tube / 0.012);
  const Vec3 blobs[] = {
      {0.35, 0.35, 0.1}, {-0.4, -0.3, 0.3}, {0.1, -0.45, -0.45}, {-0.2, 0.5, -0.3}};
  for (const Vec3& b : blobs) {
    const double d2 = (x - b.x) * (x - b.x) + (y - b.y) * (y - b.y) + (z - b.z) * (z - b.z);
    f += 0.7 * std::exp(-d2 / 0.02);
  }
  f += 0.15 * (0.5 + 0.5 * std::sin(9 * x) * std::sin(9 * y) * std::sin(9 * z)) *
       std::exp(-(x * x + y * y + z * z) / 0.5);
  return f;
}

// Trilinear interpolation in the brick's voxel coordinates g (voxel centres
// at integers), clamped to the brick; float, as the volume is.
struct Sampler {
  const float* d;
  int n[3];
  std::size_t sy, sz;  // strides of y and z
  float hi[3];         // the largest g that still has a voxel after it
  explicit Sampler(const Brick& b)
      : d(b.density.data()),
        n{b.n[0], b.n[1], b.n[2]},
        sy(static_cast<std::size_t>(b.n[0])),
        sz(static_cast<std::size_t>(b.n[0]) * static_cast<std::size_t>(b.n[1])),
        hi{static_cast<float>(b.n[0] - 1) - 1e-4F, static_cast<float>(b.n[1] - 1) - 1e-4F,
           static_cast<float>(b.n[2] - 1) - 1e-4F} {}
  float at(float gx, float gy, float gz) const {
    const float cx = std::clamp(gx, 0.0F, hi[0]), cy = std::clamp(gy, 0.0F, hi[1]),
                cz = std::clamp(gz, 0.0F, hi[2]);
    const int ix = static_cast<int>(cx), iy = static_cast<int>(cy), iz = static_cast<int>(cz);
    const float tx = cx - static_cast<float>(ix), ty = cy - static_cast<float>(iy),
                tz = cz - static_cast<float>(iz);
    const float* p = d + static_cast<std::size_t>(iz) * sz + static_cast<std::size_t>(iy) * sy +
                     static_cast<std::size_t>(ix);
    const auto lerp = [](float a, float b, float t) { return a + t * (b - a); };
    const float c00 = lerp(p[0], p[1], tx), c10 = lerp(p[sy], p[sy + 1], tx);
    const float c01 = lerp(p[sz], p[sz + 1], tx), c11 = lerp(p[sz + sy], p[sz + sy + 1], tx);
    return lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz);
  }
};

// Transfer function: density -> premultiplied colour and opacity per unit length.
void classify(double d, double out[4]) {
  const double a = std::clamp((d - 0.12) * 1.4, 0.0, 1.0);
  const double r = std::clamp(0.2 + 1.6 * d, 0.0, 1.0);
  const double g = std::clamp(0.15 + 0.9 * d * d, 0.0, 1.0);
  const double bl = std::clamp(0.9 - 0.9 * d, 0.1, 1.0);
  out[0] = r, out[1] = g, out[2] = bl, out[3] = a;
}
// Below this density a sample is transparent (classify's opacity is 0).
constexpr float kTransparent = 0.12F;
constexpr float kIso = 0.45F;

// classify() and the opacity of one step (half a voxel), tabulated over
// [0, 1] (every channel is constant above 1), nearest entry: 4096 entries
// keep every channel within 1/2000 of the function.
struct TransferTable {
  static constexpr int kEntries = 4096;
  std::array<std::array<float, 4>, kEntries + 1> rgba{};
  TransferTable() {
    for (int i = 0; i <= kEntries; ++i) {
      double cl[4];
      classify(static_cast<double>(i) / kEntries, cl);
      rgba[static_cast<std::size_t>(i)] = {static_cast<float>(cl[0]), static_cast<float>(cl[1]),
                                           static_cast<float>(cl[2]),
                                           static_cast<float>(1 - std::pow(1 - cl[3], 0.5 * 0.35))};
    }
  }
  const std::array<float, 4>& at(float d) const {
    // Never negative here, so + 0.5 and truncation is rounding (lround is a call).
    return rgba[static_cast<std::size_t>(  // NOLINT(bugprone-incorrect-roundings)
        std::clamp(d, 0.0F, 1.0F) * kEntries + 0.5F)];
  }
};
const TransferTable& transfer_table() {
  static const TransferTable table;
  return table;
}

}  // namespace

Camera Camera::orbit(double azimuth_deg, double elevation_deg, int width, int height) {
  const double az = azimuth_deg * kPi / 180, el = elevation_deg * kPi / 180;
  Camera c;
  c.dir = {-std::cos(el) * std::sin(az), -std::sin(el), -std::cos(el) * std::cos(az)};
  c.u = {std::cos(az), 0, -std::sin(az)};
  // v = u x dir, pointing up.
  c.v = {c.u.y * c.dir.z - c.u.z * c.dir.y, c.u.z * c.dir.x - c.u.x * c.dir.z,
         c.u.x * c.dir.y - c.u.y * c.dir.x};
  if (c.v.y < 0) c.v = -1.0 * c.v;
  c.width = width;
  c.height = height;
  // The field lies within radius 0.9; brick corners beyond the VDS are clipped.
  c.scale = 0.5 * std::min(width, height);
  return c;
}

Vec3 Camera::origin(double px, double py) const {
  const double sx = (px - width / 2.0) / scale, sy = -(py - height / 2.0) / scale;
  return sx * u + sy * v - kEye * dir;
}

std::array<int, 3> brick_grid(int ranks) {
  std::array<int, 3> best{ranks, 1, 1};
  int best_cost = std::numeric_limits<int>::max();
  for (int a = 1; a <= ranks; ++a)
    for (int b = 1; a * b <= ranks; ++b) {
      if (ranks % (a * b) != 0) continue;
      const int c = ranks / (a * b);
      const int cost = std::max({a, b, c}) - std::min({a, b, c});
      if (cost < best_cost) best_cost = cost, best = {a, b, c};
    }
  return best;
}

namespace {
void brick_box(int rank, int ranks, Vec3& lo, Vec3& hi, std::array<int, 3>& cell) {
  const auto g = brick_grid(ranks);
  cell = {rank % g[0], (rank / g[0]) % g[1], rank / (g[0] * g[1])};
  lo = {-1 + 2.0 * cell[0] / g[0], -1 + 2.0 * cell[1] / g[1], -1 + 2.0 * cell[2] / g[2]};
  hi = {-1 + 2.0 * (cell[0] + 1) / g[0], -1 + 2.0 * (cell[1] + 1) / g[1],
        -1 + 2.0 * (cell[2] + 1) / g[2]};
}
}  // namespace

Vec3 brick_center(int rank, int ranks) {
  Vec3 lo, hi;
  std::array<int, 3> cell;
  brick_box(rank, ranks, lo, hi, cell);
  return 0.5 * (lo + hi);
}

Brick make_brick(int rank, int ranks, int voxels) {
  Brick b;
  std::array<int, 3> cell;
  brick_box(rank, ranks, b.lo, b.hi, cell);
  const auto g = brick_grid(ranks);
  const double voxel = 2.0 / voxels;
  for (int k = 0; k < 3; ++k) {
    const int first = voxels * cell[k] / g[k], last = voxels * (cell[k] + 1) / g[k];
    b.v0[k] = std::max(0, first - 1);
    b.n[k] = std::min(voxels, last + 1) - b.v0[k];
  }
  b.density.resize(static_cast<std::size_t>(b.n[0]) * b.n[1] * b.n[2]);
  std::size_t i = 0;
  for (int z = 0; z < b.n[2]; ++z)
    for (int y = 0; y < b.n[1]; ++y)
      for (int x = 0; x < b.n[0]; ++x)
        b.density[i++] = static_cast<float>(field(-1 + (b.v0[0] + x + 0.5) * voxel,
                                                  -1 + (b.v0[1] + y + 0.5) * voxel,
                                                  -1 + (b.v0[2] + z + 0.5) * voxel));
  constexpr int kC = Brick::kCell;
  for (int k = 0; k < 3; ++k)
    b.cells[static_cast<std::size_t>(k)] = (b.n[k] - 1 + kC - 1) / kC;
  b.cell_max.assign(static_cast<std::size_t>(b.cells[0]) * b.cells[1] * b.cells[2], 0.0F);
  std::size_t c = 0;
  for (int cz = 0; cz < b.cells[2]; ++cz)
    for (int cy = 0; cy < b.cells[1]; ++cy)
      for (int cx = 0; cx < b.cells[0]; ++cx, ++c) {
        float m = 0;
        for (int z = cz * kC; z <= std::min(cz * kC + kC, b.n[2] - 1); ++z)
          for (int y = cy * kC; y <= std::min(cy * kC + kC, b.n[1] - 1); ++y)
            for (int x = cx * kC; x <= std::min(cx * kC + kC, b.n[0] - 1); ++x)
              m = std::max(m, b.density[(static_cast<std::size_t>(z) * b.n[1] + y) * b.n[0] + x]);
        b.cell_max[c] = m;
      }
  return b;
}

Footprint footprint(const Brick& b, const Camera& c) {
  double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
  for (int k = 0; k < 8; ++k) {
    const Vec3 p{(k & 1) ? b.hi.x : b.lo.x, (k & 2) ? b.hi.y : b.lo.y, (k & 4) ? b.hi.z : b.lo.z};
    const double px = c.width / 2.0 + dot(p, c.u) * c.scale;
    const double py = c.height / 2.0 - dot(p, c.v) * c.scale;
    x0 = std::min(x0, px), x1 = std::max(x1, px), y0 = std::min(y0, py), y1 = std::max(y1, py);
  }
  Footprint f;
  f.x = std::max(0, static_cast<int>(std::floor(x0)));
  f.y = std::max(0, static_cast<int>(std::floor(y0)));
  f.w = std::min(c.width, static_cast<int>(std::ceil(x1)) + 1) - f.x;
  f.h = std::min(c.height, static_cast<int>(std::ceil(y1)) + 1) - f.y;
  if (f.w < 0) f.w = 0;
  if (f.h < 0) f.h = 0;
  return f;
}

Footprint footprint(int rank, int ranks, const Camera& c) {
  Brick box;
  std::array<int, 3> cell;
  brick_box(rank, ranks, box.lo, box.hi, cell);
  return footprint(box, c);
}

std::vector<int> view_layers(int ranks, const Camera& c) {
  // View order: nearer bricks (smaller depth along the view direction) on top.
  std::vector<int> order(static_cast<std::size_t>(ranks));
  std::iota(order.begin(), order.end(), 0);
  std::vector<double> depth(order.size());
  for (int r = 0; r < ranks; ++r)
    depth[static_cast<std::size_t>(r)] = dot(brick_center(r, ranks), c.dir);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return depth[static_cast<std::size_t>(a)] < depth[static_cast<std::size_t>(b)];
  });
  std::vector<int> layer(order.size());
  for (std::size_t i = 0; i < order.size(); ++i)
    layer[static_cast<std::size_t>(order[i])] = ranks - 1 - static_cast<int>(i);
  return layer;
}

void render(const Brick& b, const Camera& c, const Footprint& f, Mode mode, int voxels,
            std::vector<float>& rgba, std::vector<float>& depth) {
  const std::size_t n = static_cast<std::size_t>(f.w) * static_cast<std::size_t>(f.h);
  rgba.assign(4 * n, 0.0F);
  depth.assign(mode == Mode::iso ? n : 0, std::numeric_limits<float>::infinity());
  const double voxel = 2.0 / voxels;
  const double step = 0.5 * voxel;
  const Sampler s(b);
  const TransferTable& table = transfer_table();
  const float skip_below = mode == Mode::iso ? kIso : kTransparent;
  constexpr int kC = Brick::kCell;
  // Voxel coordinates along a ray: g(t) = go + t * gd (voxel centres at integers).
  const double gd[3] = {c.dir.x / voxel, c.dir.y / voxel, c.dir.z / voxel};
  const auto to_g = [&](Vec3 p, double g[3]) {
    for (int k = 0; k < 3; ++k)
      g[k] = (get(p, k) + 1) / voxel - 0.5 - b.v0[static_cast<std::size_t>(k)];
  };
  const auto sample_world = [&](Vec3 p) {
    double g[3];
    to_g(p, g);
    return static_cast<double>(
        s.at(static_cast<float>(g[0]), static_cast<float>(g[1]), static_cast<float>(g[2])));
  };
  // Blocks along a ray (a 3D DDA in block units): the block's index on each
  // axis, and the ray parameter where the ray crosses into the next.
  double inv_gd[3], t_delta[3];
  int dir_step[3];
  for (int a = 0; a < 3; ++a) {
    const bool flat = std::abs(gd[a]) < 1e-12;
    inv_gd[a] = flat ? 0 : 1 / gd[a];
    t_delta[a] = flat ? 1e300 : kC * std::abs(inv_gd[a]);
    dir_step[a] = gd[a] > 0 ? 1 : -1;
  }
  const auto block_max = [&](const int cell[3]) {
    int ci[3];
    for (int a = 0; a < 3; ++a)
      ci[a] = std::clamp(cell[a], 0, b.cells[static_cast<std::size_t>(a)] - 1);
    return b.cell_max[(static_cast<std::size_t>(ci[2]) * b.cells[1] + ci[1]) * b.cells[0] + ci[0]];
  };
  for (int y = 0; y < f.h; ++y)
    for (int x = 0; x < f.w; ++x) {
      const Vec3 o = c.origin(f.x + x + 0.5, f.y + y + 0.5);
      // Slab test against the brick.
      double t0 = 0, t1 = 1e30;
      for (int k = 0; k < 3; ++k) {
        const double od = get(o, k), dd = get(c.dir, k);
        const double lo = get(b.lo, k), hi = get(b.hi, k);
        if (std::abs(dd) < 1e-12) {
          if (od < lo || od >= hi) t1 = -1;
          continue;
        }
        double a = (lo - od) / dd, e = (hi - od) / dd;
        if (a > e) std::swap(a, e);
        t0 = std::max(t0, a), t1 = std::min(t1, e);
      }
      if (t1 <= t0) continue;
      const std::size_t i =
          static_cast<std::size_t>(y) * static_cast<std::size_t>(f.w) + static_cast<std::size_t>(x);
      double go[3];
      to_g(o, go);
      // Samples at t = k * step: [t0, t1) owns every k with t0 <= k * step < t1.
      // The ray is walked block by block; an empty block is stepped over
      // whole, a block with content sampled step by step.
      float acc[4] = {0, 0, 0, 0};
      const float dg[3] = {static_cast<float>(step * gd[0]), static_cast<float>(step * gd[1]),
                           static_cast<float>(step * gd[2])};
      const double k_last = std::ceil(t1 / step);  // the first k past the brick
      const double inv_step = 1 / step;
      double k = std::ceil(t0 / step);
      int cell[3];
      double t_next[3];
      for (int a = 0; a < 3; ++a) {
        const double g = go[a] + k * step * gd[a];
        cell[a] = static_cast<int>(std::floor(g / kC));
        const double bound = kC * (cell[a] + (dir_step[a] > 0 ? 1 : 0));
        t_next[a] = inv_gd[a] == 0 ? 1e300 : (bound - go[a]) * inv_gd[a];
      }
      bool done = false;
      while (!done && k < k_last) {
        const int a = t_next[0] < t_next[1] ? (t_next[0] < t_next[2] ? 0 : 2)
                                            : (t_next[1] < t_next[2] ? 1 : 2);
        const double k_next = std::min(k_last, std::max(k, std::ceil(t_next[a] * inv_step)));
        const bool empty = block_max(cell) < skip_below;
        cell[a] += dir_step[a];
        t_next[a] += t_delta[a];
        if (empty || k_next <= k) {  // nothing to see in this block
          k = std::max(k, k_next);
          continue;
        }
        const double t = k * step;
        float g[3] = {static_cast<float>(go[0] + t * gd[0]), static_cast<float>(go[1] + t * gd[1]),
                      static_cast<float>(go[2] + t * gd[2])};
        for (; k < k_next; k += 1, g[0] += dg[0], g[1] += dg[1], g[2] += dg[2]) {
          const float d = s.at(g[0], g[1], g[2]);
          if (mode == Mode::volume) {
            const std::array<float, 4>& cl = table.at(d);
            const float w = (1 - acc[3]) * cl[3];
            acc[0] += w * cl[0], acc[1] += w * cl[1], acc[2] += w * cl[2], acc[3] += w;
            if (acc[3] >= 0.995F) {  // opaque: nothing behind shows
              done = true;
              break;
            }
            continue;
          }
          // iso: the first sample at or above the iso value is the surface; a
          // ray that enters a brick already inside hits at the brick's face,
          // which the nearer brick's own hit hides whenever it had one.
          if (d < kIso) continue;
          const double th = k * step;
          const Vec3 p = o + th * c.dir;
          const double e = voxel;
          Vec3 nrm{sample_world(p + Vec3{e, 0, 0}) - sample_world(p - Vec3{e, 0, 0}),
                   sample_world(p + Vec3{0, e, 0}) - sample_world(p - Vec3{0, e, 0}),
                   sample_world(p + Vec3{0, 0, e}) - sample_world(p - Vec3{0, 0, e})};
          const double len = std::sqrt(dot(nrm, nrm));
          if (len > 0) nrm = (-1.0 / len) * nrm;
          const Vec3 light{0.4, 0.7, -0.6};
          const double lambert =
              std::max(0.0, dot(nrm, (1 / std::sqrt(dot(light, light))) * light));
          const double shade = 0.2 + 0.8 * std::abs(lambert);
          acc[0] = static_cast<float>(shade * 0.95);
          acc[1] = static_cast<float>(shade * 0.75);
          acc[2] = static_cast<float>(shade * 0.35);
          acc[3] = 1.0F;
          depth[i] = static_cast<float>(th);
          done = true;
          break;
        }
      }
      for (std::size_t ch = 0; ch < 4; ++ch)
        rgba[4 * i + ch] = acc[ch];
    }
}

}  // namespace tw::support
