// The paper's model and tables (paper.hpp).
#include "tilewire/model/paper.hpp"

#include <cmath>
#include <string>

#include "tilewire/core/error.hpp"

namespace tw::model {
namespace {

constexpr PaperRow kRows[] = {
    {1, 1280, 1024, 16, {{{4.3, 1}, {8.5, 1}, {9.8, 1}, {8.5, 1}, {18.3, 1}, {31, 0}}}},
    {1, 1280, 1024, 1024, {{{4.3, 1}, {8.5, 1}, {19.8, 1}, {8.5, 1}, {31, 0}, {43.8, 1}}}},
    {2, 2048, 1536, 16, {{{10.3, 1}, {20.5, 1}, {23.2, 1}, {20.5, 1}, {43.7, 1}, {74.4, 1}}}},
    {2, 2048, 1536, 1024, {{{10.3, 1}, {20.5, 1}, {33.3, 1}, {20.5, 1}, {53.8, 1}, {84.5, 1}}}},
};

int agreeing(const PaperParams& p, bool compositing_only) {
  int k = 0;
  for (const PaperRow& r : kRows) {
    const PaperTerms t = paper_terms(r.width, r.height, r.n, p);
    for (int c = 0; c < kPaperColumns; ++c) {
      if (compositing_only && c != static_cast<int>(PaperColumn::compositing)) continue;
      k += r.ms[c].agrees(t.ms[c]) ? 1 : 0;
    }
  }
  return k;
}

}  // namespace

std::string_view column_name(PaperColumn c) noexcept {
  switch (c) {
    case PaperColumn::sync_max:
      return "synchronization (max)";
    case PaperColumn::acquisition_max:
      return "acquisition (max)";
    case PaperColumn::compositing:
      return "compositing";
    case PaperColumn::display:
      return "display";
    case PaperColumn::latency_min:
      return "interactive latency (min)";
    case PaperColumn::latency_max:
      return "interactive latency (max)";
  }
  return "?";
}

PaperTerms paper_terms(int width, int height, int n, const PaperParams& p) {
  if (width <= 0 || height <= 0)
    throw Error("paper model: image size " + std::to_string(width) + "x" + std::to_string(height) +
                " is not positive");
  if (n <= 0) throw Error("paper model: N = " + std::to_string(n) + " stages; need at least 1");
  if (!(p.dt_us > 0)) throw Error("paper model: dt must be positive (us per packet-stage)");
  if (p.packet_bytes == 0) throw Error("paper model: packet size 0 bytes");
  if (!(p.display_mbs > 0)) throw Error("paper model: the display rate must be positive (MB/s)");
  if (p.bytes_per_pixel <= 0) throw Error("paper model: bytes per pixel must be positive");
  const double bytes = double(width) * height * p.bytes_per_pixel;
  PaperTerms t;
  t.packets = static_cast<std::int64_t>(std::ceil(bytes / double(p.packet_bytes)));
  const double display = bytes / (p.display_mbs * 1e6) * 1e3;
  const double compositing = double(t.packets + n - 1) * p.dt_us / 1e3;
  const double sync = display / 2;  // half the scan-out of one image
  t.ms = {sync,
          display,
          compositing,
          display,
          compositing + display,
          sync + display + compositing + display};
  return t;
}

bool Published::agrees(double computed) const noexcept {
  // A hair of slack: 9.75 rounds to 9.8 however the binary value falls.
  return std::abs(computed - value) <= 0.5 * std::pow(10.0, -decimals) + 1e-9;
}

std::span<const PaperRow> paper_rows() noexcept {
  return kRows;
}

PaperFit fit_paper() {
  PaperFit f;
  f.cells = static_cast<int>(std::size(kRows)) * kPaperColumns;
  const int rows = static_cast<int>(std::size(kRows));
  PaperParams p;
  for (std::size_t b = 1024; b <= 4096; ++b) {
    p.packet_bytes = b;
    if (agreeing(p, true) != rows) continue;
    if (f.packet_lo == 0) f.packet_lo = b;
    f.packet_hi = b;
  }
  p.packet_bytes = f.packet_hi != 0 ? f.packet_hi : 4096;
  // The widest run of rates with the most agreeing cells.
  int best = -1;
  double run_lo = 0;
  int run_count = -1;
  for (int step = 40000; step <= 52000; ++step) {
    p.display_mbs = step / 100.0;
    const int k = agreeing(p, false);
    if (k != run_count) run_lo = p.display_mbs, run_count = k;
    const bool better =
        k > best || (k == best && p.display_mbs - run_lo > f.rate_hi_mbs - f.rate_lo_mbs);
    if (better) best = k, f.rate_lo_mbs = run_lo, f.rate_hi_mbs = p.display_mbs;
  }
  f.cells_agreeing = best;
  f.params = p;
  f.params.display_mbs = (f.rate_lo_mbs + f.rate_hi_mbs) / 2;
  return f;
}

}  // namespace tw::model
