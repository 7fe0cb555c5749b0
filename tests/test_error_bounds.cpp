// Trying to break error_bound_lsb: for `over` and `under` chains in every
// format, an exhaustive search over a reduced grid of (colour, alpha) layers
// for N = 2 and 3, and hill climbing from random starts for N up to 256. Any
// chain whose kernel result is further from float64 than the bound fails.
// The worst case found is printed beside the bound (docs/ACCURACY.md).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "tilewire/compositor/kernels.hpp"
#include "tilewire/compositor/precision.hpp"

namespace tw::compositor {
namespace {

// One layer of a test chain: premultiplied colour (the same in R, G, B) and
// alpha, as fractions of 1, exactly representable in the format under test.
struct Layer {
  double c = 0, a = 0;
};

double quantum(PixelFormat f) {
  return f == PixelFormat::rgba8 ? 255.0 : f == PixelFormat::rgba16 ? 65535.0 : 0.0;
}

// Snaps (c, a) to the format's grid with c <= a.
Layer snap(PixelFormat f, double c, double a) {
  a = std::clamp(a, 0.0, 1.0);
  c = std::clamp(c, 0.0, a);
  if (const double q = quantum(f); q > 0) {
    a = std::round(a * q) / q;
    c = std::min(std::round(c * q) / q, a);
  } else {
    a = static_cast<float>(a);
    c = std::min(static_cast<double>(static_cast<float>(c)), a);
  }
  return {c, a};
}

// The float64 result of a chain in the operator's own order: `under` from
// the front (layer 0) back, `over` from the back (layer 0) forward.
void reference(Operator op, const std::vector<Layer>& chain, double& c, double& a) {
  c = chain[0].c;
  a = chain[0].a;
  for (std::size_t i = 1; i < chain.size(); ++i) {
    const Layer& l = chain[i];
    if (op == Operator::under) {
      c += (1 - a) * l.c;
      a += (1 - a) * l.a;
    } else {
      c = l.c + (1 - l.a) * c;
      a = l.a + (1 - l.a) * a;
    }
  }
}

// Errors (8-bit LSB, worst channel) of many chains at once: chain p's layer k
// is chains[p][k]; every chain has the same length. One kernel call per layer
// over all chains, so the search runs at the kernels' speed.
template <typename T>
void kernel_errors(Operator op, PixelFormat f, const std::vector<std::vector<Layer>>& chains,
                   std::vector<double>& err) {
  const std::size_t n = chains.size();
  const std::size_t layers = chains[0].size();
  const double q = quantum(f);
  const auto to_t = [&](double v) {
    if constexpr (std::is_same_v<T, float>) return static_cast<float>(v);
    return static_cast<T>(std::lround(v * q));
  };
  const auto to_d = [&](T v) {
    if constexpr (std::is_same_v<T, float>) return static_cast<double>(v);
    return static_cast<double>(v) / q;
  };
  std::vector<T> acc(4 * n), layer(4 * n);
  for (std::size_t p = 0; p < n; ++p) {
    const Layer& l = chains[p][0];
    acc[4 * p] = acc[4 * p + 1] = acc[4 * p + 2] = to_t(l.c);
    acc[4 * p + 3] = to_t(l.a);
  }
  for (std::size_t k = 1; k < layers; ++k) {
    for (std::size_t p = 0; p < n; ++p) {
      const Layer& l = chains[p][k];
      layer[4 * p] = layer[4 * p + 1] = layer[4 * p + 2] = to_t(l.c);
      layer[4 * p + 3] = to_t(l.a);
    }
    composite(op, f, acc.data(), nullptr, layer.data(), nullptr, n);
  }
  err.resize(n);
  for (std::size_t p = 0; p < n; ++p) {
    double c = 0, a = 0;
    reference(op, chains[p], c, a);
    err[p] = 255.0 * std::max(std::abs(to_d(acc[4 * p]) - c), std::abs(to_d(acc[4 * p + 3]) - a));
  }
}

void errors(Operator op, PixelFormat f, const std::vector<std::vector<Layer>>& chains,
            std::vector<double>& err) {
  switch (f) {
    case PixelFormat::rgba8:
      return kernel_errors<std::uint8_t>(op, f, chains, err);
    case PixelFormat::rgba16:
      return kernel_errors<std::uint16_t>(op, f, chains, err);
    case PixelFormat::rgba32f:
      return kernel_errors<float>(op, f, chains, err);
    case PixelFormat::rgb8_z24:  // a wire format: nothing blends in it
      FAIL() << "rgb8_z24 has no blending kernels";
  }
}

// Alphas and colours where rounding is hardest: near 0, near 1, near 1/2.
std::vector<Layer> grid(PixelFormat f) {
  const double q = quantum(f) > 0 ? quantum(f) : 255.0;
  std::vector<Layer> out;
  for (double a : {0.0, 1.0, 2.0, 3.0, 127.0, 128.0, 129.0, 252.0, 253.0, 254.0, 255.0}) {
    a /= 255.0;
    for (double c : {0.0, 1.0 / q, a / 2, a - 1.0 / q, a}) {
      const Layer l = snap(f, c, a);
      if (std::none_of(out.begin(), out.end(),
                       [&](const Layer& o) { return o.c == l.c && o.a == l.a; }))
        out.push_back(l);
    }
  }
  return out;
}

double exhaustive_worst(Operator op, PixelFormat f, int layers) {
  const std::vector<Layer> g = grid(f);
  std::vector<std::vector<Layer>> chains;
  std::vector<std::size_t> idx(static_cast<std::size_t>(layers), 0);
  for (;;) {
    std::vector<Layer> chain;
    for (std::size_t i : idx)
      chain.push_back(g[i]);
    chains.push_back(std::move(chain));
    std::size_t k = 0;
    while (k < idx.size() && ++idx[k] == g.size())
      idx[k++] = 0;
    if (k == idx.size()) break;
  }
  std::vector<double> err;
  errors(op, f, chains, err);
  return *std::max_element(err.begin(), err.end());
}

// Hill climbing: `climbers` chains from random starts; each round changes
// one layer of each chain and keeps the change when the error does not drop.
double climb_worst(Operator op, PixelFormat f, int layers, int rounds, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const auto random_layer = [&] {
    // Mostly extreme alphas, where rounding and alpha feedback bite.
    const double r = u(rng);
    const double a = r < 0.3 ? u(rng) * 4 / 255 : r < 0.6 ? 1 - u(rng) * 4 / 255 : u(rng);
    return snap(f, a * (u(rng) < 0.5 ? 1.0 : u(rng)), a);
  };
  constexpr std::size_t kClimbers = 128;
  std::vector<std::vector<Layer>> chains(kClimbers);
  for (auto& c : chains)
    for (int k = 0; k < layers; ++k)
      c.push_back(random_layer());
  std::vector<double> best, err;
  errors(op, f, chains, best);
  for (int round = 0; round < rounds; ++round) {
    std::vector<std::vector<Layer>> trial = chains;
    std::vector<std::size_t> changed(kClimbers);
    for (std::size_t p = 0; p < kClimbers; ++p) {
      changed[p] = rng() % static_cast<std::size_t>(layers);
      const Layer old = trial[p][changed[p]];
      trial[p][changed[p]] = u(rng) < 0.5 ? random_layer()
                                          : snap(f, old.c + (u(rng) - 0.5) * 4 / 255,
                                                 old.a + (u(rng) - 0.5) * 4 / 255);
    }
    errors(op, f, trial, err);
    for (std::size_t p = 0; p < kClimbers; ++p)
      if (err[p] >= best[p]) {
        best[p] = err[p];
        chains[p] = std::move(trial[p]);
      }
  }
  return *std::max_element(best.begin(), best.end());
}

struct Case {
  Operator op;
  PixelFormat f;
};
const Case kCases[] = {
    {Operator::under, PixelFormat::rgba8},   {Operator::over, PixelFormat::rgba8},
    {Operator::under, PixelFormat::rgba16},  {Operator::over, PixelFormat::rgba16},
    {Operator::under, PixelFormat::rgba32f}, {Operator::over, PixelFormat::rgba32f}};

TEST(ErrorBounds, NoChainOnTheGridExceedsTheBound) {
  for (const Case& c : kCases)
    for (int n : {2, 3}) {
      const double worst = exhaustive_worst(c.op, c.f, n);
      const double bound = error_bound_lsb(c.op, c.f, n);
      std::printf("grid   %-5s %-7s N=%-3d worst %.6f LSB, bound %.6f\n",
                  std::string(operator_name(c.op)).c_str(), std::string(format_name(c.f)).c_str(),
                  n, worst, bound);
      EXPECT_LE(worst, bound * (1 + 1e-12))
          << operator_name(c.op) << " " << format_name(c.f) << " N=" << n;
    }
}

TEST(ErrorBounds, HillClimbingFindsNothingBeyondTheBound) {
  for (const Case& c : kCases)
    for (int n : {4, 8, 16, 64, 256}) {
      const int rounds = n <= 16 ? 1500 : n == 64 ? 600 : 250;
      const double worst = climb_worst(c.op, c.f, n, rounds, 1000U + static_cast<unsigned>(n));
      const double bound = error_bound_lsb(c.op, c.f, n);
      std::printf("climb  %-5s %-7s N=%-3d worst %.6f LSB, bound %.6f\n",
                  std::string(operator_name(c.op)).c_str(), std::string(format_name(c.f)).c_str(),
                  n, worst, bound);
      EXPECT_LE(worst, bound * (1 + 1e-12))
          << operator_name(c.op) << " " << format_name(c.f) << " N=" << n;
    }
}

// The search has teeth: front to back at N = 4 it finds chains beyond the
// old bound (N - 1) * 0.5 LSB, which ignored the alpha's error.
TEST(ErrorBounds, TheSearchBreaksTheOldUnderBound) {
  const double worst = climb_worst(Operator::under, PixelFormat::rgba8, 4, 400, 7);
  EXPECT_GT(worst, 3 * 0.5) << "hill climbing is too weak to find the known hard cases";
}

}  // namespace
}  // namespace tw::compositor
