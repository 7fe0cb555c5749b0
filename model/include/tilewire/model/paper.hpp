// The Sepia-2 paper's latency model and its two published tables, so that
// tw-model --paper can recompute every row from the paper's own parameters
// and say, with the arithmetic, which figures follow from them and which
// do not (docs/PERFORMANCE.md, "The frame model").
//
//   latency = synchronization + acquisition + compositing + display
//   compositing = (p + N - 1) dt        p packets through N stages
//   acquisition, display = the image at the display link's rate
//   synchronization = 0 to half a frame interval (the display's scan-out)
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

namespace tw::model {

struct PaperParams {
  double dt_us = 10;                // one packet through one stage
  std::size_t packet_bytes = 4096;  // the paper says 1024 to 4096
  double display_mbs = 495;         // DVI, 10^6 bytes per second
  int bytes_per_pixel = 3;          // RGB
};

// The six columns of a row: synchronization and acquisition are ranges
// from 0 (their maxima here), latency a range from min to max.
enum class PaperColumn : std::uint8_t {
  sync_max,
  acquisition_max,
  compositing,
  display,
  latency_min,
  latency_max
};
inline constexpr int kPaperColumns = 6;
std::string_view column_name(PaperColumn c) noexcept;

struct PaperTerms {
  std::int64_t packets = 0;  // p: the image in packets
  std::array<double, kPaperColumns> ms{};
  double operator[](PaperColumn c) const noexcept { return ms[static_cast<int>(c)]; }
};
// Throws tw::Error naming a bad parameter (size, N, dt, packet, rate).
PaperTerms paper_terms(int width, int height, int n, const PaperParams& p);

// A published figure and its precision: a computed value agrees with it
// when it rounds to it, i.e. lies within half a unit of its last digit.
struct Published {
  double value = 0;
  int decimals = 1;
  bool agrees(double computed) const noexcept;
};
struct PaperRow {
  int table = 0;  // 1 or 2
  int width = 0, height = 0, n = 0;
  std::array<Published, kPaperColumns> ms{};
};
std::span<const PaperRow> paper_rows() noexcept;

// The parameters that reproduce the tables: the packet sizes in the stated
// 1024-4096 B that reproduce every compositing figure (the largest is
// used), then the display rates (0.01 MB/s steps) that reproduce the most
// cells, as an interval; its midpoint is used.
struct PaperFit {
  std::size_t packet_lo = 0, packet_hi = 0;  // 0: no size reproduces them all
  double rate_lo_mbs = 0, rate_hi_mbs = 0;
  int cells_agreeing = 0, cells = 0;
  PaperParams params;
};
PaperFit fit_paper();

}  // namespace tw::model
