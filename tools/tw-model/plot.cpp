// tw-model --plot: the predicted terms of a frame against N on log-log
// axes, one line per term, and tw-pipeline's measured frames as markers.
#include <fmt/core.h>

#include <algorithm>
#include <cmath>

#include "canvas.hpp"
#include "tool.hpp"

namespace tw::model {
namespace {

struct Series {
  const char* name;
  double Prediction::*term;
  std::uint8_t colour[3];
};

}  // namespace

void plot(const std::string& path, const std::vector<Prediction>& predicted,
          const std::vector<Validation>& measured, const std::string& title) {
  const int W = 1000, H = 640, L = 90, R = 200, T = 50, B = 70;
  support::Canvas cv(W, H);
  const std::uint8_t black[3] = {0, 0, 0}, grey[3] = {215, 215, 215};
  const Series series[] = {
      {"frame (min)", &Prediction::latency_min_us, {0, 0, 0}},
      {"compositing", &Prediction::compositing_us, {215, 48, 39}},
      {"exchange", &Prediction::exchange_us, {49, 54, 149}},
      {"barrier", &Prediction::barrier_us, {116, 173, 209}},
      {"routing", &Prediction::routing_us, {26, 152, 80}},
      {"display", &Prediction::display_us, {153, 112, 171}},
      {"image readback", &Prediction::acquisition_us, {230, 145, 56}},
  };
  double nmin = 2, nmax = 65536, ymin = 1e9, ymax = 1;
  for (const Prediction& p : predicted) {
    nmin = std::min(nmin, double(p.ranks));
    nmax = std::max(nmax, double(p.ranks));
    for (const Series& s : series)
      if (p.*s.term > 0) ymin = std::min(ymin, p.*s.term), ymax = std::max(ymax, p.*s.term);
  }
  for (const Validation& v : measured)
    ymin = std::min(ymin, v.frame_us), ymax = std::max(ymax, v.frame_us);
  const double y0 = std::floor(std::log10(std::max(ymin, 1e-3))), y1 = std::ceil(std::log10(ymax));
  const double x0 = std::floor(std::log2(nmin)), x1 = std::ceil(std::log2(nmax));
  const auto X = [&](double n) {
    return L + static_cast<int>((std::log2(n) - x0) / (x1 - x0) * (W - L - R));
  };
  const auto Y = [&](double us) {
    const double v = std::clamp(std::log10(std::max(us, 1e-9)), y0, y1);
    return T + static_cast<int>((y1 - v) / (y1 - y0) * (H - T - B));
  };
  for (double e = y0; e <= y1; ++e) {
    cv.rect(L, Y(std::pow(10, e)), W - R, Y(std::pow(10, e)), grey);
    cv.text(10, Y(std::pow(10, e)) - 5, fmt::format("1E{:.0f}", e), black);
  }
  for (double e = x0; e <= x1; e += 2) {
    cv.rect(X(std::exp2(e)), T, X(std::exp2(e)), H - B, grey);
    cv.text(X(std::exp2(e)) - 10, H - B + 10, fmt::format("{:.0f}", std::exp2(e)), black);
  }
  cv.rect(L, H - B, W - R, H - B, black);
  cv.rect(L, T, L, H - B, black);
  cv.text(L + 250, H - 30, "ranks n (log)", black);
  cv.text(8, 12, "predicted us per frame (log) - " + title, black);
  // Lines: dots along each segment between successive N.
  for (std::size_t k = 0; k < std::size(series); ++k) {
    const Series& s = series[k];
    for (std::size_t i = 0; i + 1 < predicted.size(); ++i) {
      const Prediction &a = predicted[i], &b = predicted[i + 1];
      if (!(a.*s.term > 0 && b.*s.term > 0)) continue;
      const int xa = X(a.ranks), xb = X(b.ranks), ya = Y(a.*s.term), yb = Y(b.*s.term);
      const int steps = std::max({1, std::abs(xb - xa), std::abs(yb - ya)});
      for (int t = 0; t <= steps; ++t) {
        const int x = xa + (xb - xa) * t / steps, y = ya + (yb - ya) * t / steps;
        cv.rect(x, y, x + 1, y + 1, s.colour);
      }
    }
    for (const Prediction& p : predicted)
      if (p.*s.term > 0) cv.marker(X(p.ranks), Y(p.*s.term), 0, s.colour);
    const int ly = T + 20 + 22 * static_cast<int>(k);
    cv.rect(W - R + 15, ly + 4, W - R + 35, ly + 6, s.colour);
    cv.text(W - R + 42, ly, s.name, black);
  }
  for (const Validation& v : measured)
    cv.marker(X(v.ranks), Y(v.frame_us), 1, black);
  if (!measured.empty()) {
    const int ly = T + 20 + 22 * static_cast<int>(std::size(series));
    cv.marker(W - R + 25, ly + 5, 1, black);
    cv.text(W - R + 42, ly, "measured frame", black);
  }
  cv.save_png(path);
}

}  // namespace tw::model
