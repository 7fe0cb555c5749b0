// tilewire's frame-latency model (frame_model.hpp).
#include "tilewire/model/frame_model.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "tilewire/compositor/precision.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/routing/packet.hpp"
#include "tilewire/routing/router.hpp"
#include "tilewire/verbs/channel.hpp"

namespace tw::model {
namespace {

// What a connection's set-up sends through the bootstrap root: a ring's
// address, length and key, and the endpoint's address.
constexpr double kAddressBytes = 64;

void positive(double v, const char* what) {
  if (!(v > 0) || !std::isfinite(v))
    throw Error(std::string("tw-model: ") + what + " must be positive (got " + std::to_string(v) +
                ")");
}
void not_negative(double v, const char* what) {
  if (!(v >= 0) || !std::isfinite(v))
    throw Error(std::string("tw-model: ") + what + " must not be negative (got " +
                std::to_string(v) + ")");
}

std::int64_t packets_of_rows(int rows, int rpp) {
  return rows <= 0 ? 0 : (rows + rpp - 1) / rpp;
}

}  // namespace

std::size_t slot_bytes(std::size_t packet_bytes) noexcept {
  return std::bit_ceil(packet_bytes + sizeof(verbs::SlotHeader) + sizeof(routing::PacketHeader));
}

void check(const Machine& m) {
  not_negative(m.net.hop_us, "hop latency (hop_us)");
  not_negative(m.net.overhead_us, "post overhead (overhead_us)");
  positive(m.net.bw_gbs, "link bandwidth (link_gbs)");
  positive(m.net.record_bytes, "routing record size (record_bytes)");
  not_negative(m.net.switch_us, "wake-up cost (switch_us)");
  if (m.net.cores < 0) throw Error("tw-model: cores must not be negative");
  positive(m.compose_mpx, "compositing rate (compose_mpx)");
  not_negative(m.dt_us, "packet-stage time (dt_us)");
  not_negative(m.dt_packet_bytes, "dt's packet size (dt_packet_bytes)");
  not_negative(m.dt_fixed_us, "dt's fixed part (dt_fixed_us)");
  if (m.dt_fixed_us > m.dt_us && m.dt_us > 0)
    throw Error("tw-model: dt's fixed part (dt_fixed_us) exceeds dt (dt_us)");
  not_negative(m.route_ns_per_source, "routing cost per source (route_ns_per_source)");
  not_negative(m.route_ns_per_overlap, "routing cost per overlap (route_ns_per_overlap)");
  positive(m.acquire_gbs, "acquisition rate (acquire_gbs)");
  not_negative(m.display_gbs, "display rate (display_gbs)");
  not_negative(m.connect_us, "connection set-up (connect_us)");
  not_negative(m.setup_fixed_us, "fixed set-up (setup_fixed_us)");
  not_negative(m.wake_us, "wake-up a packet (wake_us)");
  positive(m.bootstrap_gbs, "bootstrap rate (bootstrap_gbs)");
  not_negative(m.handoff_us, "declared hand-off (handoff_us)");
  if (m.fanout < 2) throw Error("tw-model: the tree's fan-out must be at least 2");
  if (m.slots == 0) throw Error("tw-model: slots per channel must be positive");
}

void check(const Scene& s) {
  if (s.width <= 0 || s.height <= 0)
    throw Error("tw-model: VDS size " + std::to_string(s.width) + "x" + std::to_string(s.height) +
                " is not positive");
  if (s.tile <= 0) throw Error("tw-model: tile size must be positive");
  if (s.packet_bytes == 0) throw Error("tw-model: packet size 0 bytes (packet_bytes)");
  positive(s.fps, "frame rate (fps)");
  positive(s.wire_bpp, "bytes per pixel on the wire (wire_bpp)");
  not_negative(s.acquire_bpp, "bytes per pixel acquired (acquire_bpp)");
  positive(s.display_bpp, "bytes per pixel displayed (display_bpp)");
}

double stage_bpp(const Scene& s, int layers, bool partial) {
  if (!s.mixed || !partial) return s.wire_bpp;
  const double colour = double(compositor::bytes_per_pixel(s.format));
  const auto row_fits = static_cast<std::size_t>(
      std::max(1.0, double(s.packet_bytes) / std::min(s.tile, s.width) - (s.wire_bpp - colour)));
  const compositor::IntermediateChoice c =
      compositor::choose_intermediate(s.op, s.format, std::max(1, layers), s.budget_lsb, row_fits);
  return s.wire_bpp - colour + double(compositor::bytes_per_pixel(c.intermediate));
}

int rows_per_packet(const Scene& s, double bpp) {
  const double row = double(std::min(s.tile, s.width)) * bpp;
  return std::max(1, static_cast<int>(double(s.packet_bytes) / row));
}

int packet_grid_rows(const Scene& s, int sources) {
  return rows_per_packet(s, stage_bpp(s, sources, sources >= 3));
}

LayoutShape full_overlap_shape(int n, const Scene& s) {
  check(s);
  if (n <= 0) throw Error("tw-model: N = " + std::to_string(n) + " ranks; need at least 1");
  const int rpp = packet_grid_rows(s, n);
  const int tile_h = std::min(s.tile, s.height);
  const std::int64_t tiles_x = (s.width + s.tile - 1) / std::min(s.tile, s.width);
  const std::int64_t tiles_y = (s.height + tile_h - 1) / tile_h;
  const int last_rows = s.height - static_cast<int>(tiles_y - 1) * tile_h;
  const std::int64_t per_column =
      (tiles_y - 1) * packets_of_rows(tile_h, rpp) + packets_of_rows(last_rows, rpp);
  LayoutShape sh;
  sh.ranks = n;
  sh.chain_max = n;
  sh.chain_mean = n;
  sh.packets_max = tiles_x * per_column;
  sh.packets_total = sh.packets_max * n;
  sh.receives_total =
      sh.packets_max * (n - 1);  // every stage but the head; the tail is the display
  // The busiest sender: a middle stage when there is one (its intermediate is the widest).
  sh.packet_rows = rpp;
  sh.widest_bpp = stage_bpp(s, n, n >= 3);
  sh.image_px_max = std::int64_t{s.width} * s.height;
  sh.bytes_max = double(sh.image_px_max) * sh.widest_bpp;
  // Heads and the tail send the source format, the middle stages the widest.
  sh.bytes_total = double(sh.image_px_max) *
                   (n >= 3 ? 2 * s.wire_bpp + (n - 2) * sh.widest_bpp : n * s.wire_bpp);
  sh.overlaps_max = tiles_x * tiles_y * n;
  sh.peers_max = std::min(n - 1, 2);  // up and down the chain (the tail's down is the display)
  sh.display_bytes_max = static_cast<std::int64_t>(double(sh.image_px_max) * s.display_bpp);
  return sh;
}

LayoutShape shape_of(routing::Layout l, const Scene& s) {
  check(s);
  l.tile_width = std::min(s.tile, l.vds_width);
  l.tile_height = std::min(s.tile, l.vds_height);
  l.validate();
  const routing::Routes r = routing::route(l, routing::Order::front_to_back);
  int ranks = 0;
  for (const routing::Source& src : l.sources)
    ranks = std::max(ranks, src.rank + 1);
  for (const routing::Display& d : l.displays)
    ranks = std::max(ranks, d.rank + 1);
  if (ranks == 0) throw Error("tw-model: the layout has no sources");
  std::vector<routing::Rect> image(static_cast<std::size_t>(ranks));
  std::vector<routing::Rect> shows(static_cast<std::size_t>(ranks));
  for (const routing::Source& src : l.sources)
    image[static_cast<std::size_t>(src.rank)] = routing::intersect(src.rect, l.vds());
  for (const routing::Display& d : l.displays)
    shows[static_cast<std::size_t>(d.rank)] = d.rect;
  std::vector<std::int64_t> packets(image.size()), overlaps(image.size()), shown(image.size());
  std::vector<std::vector<int>> peers(image.size());
  const auto link = [&](int a, int b) {
    if (a == b) return;
    peers[static_cast<std::size_t>(a)].push_back(b);
    peers[static_cast<std::size_t>(b)].push_back(a);
  };
  const int rpp = packet_grid_rows(s, static_cast<int>(l.sources.size()));
  std::vector<double> bytes(image.size());
  LayoutShape sh;
  sh.ranks = ranks;
  sh.packet_rows = rpp;
  int used = 0;
  double chains = 0;
  for (std::int32_t t = 0; t < r.tiles; ++t) {
    const auto stages = r.stages(t);
    const routing::Rect tr = l.tile_rect(t);
    if (!stages.empty()) {
      ++used;
      chains += double(stages.size());
      sh.chain_max = std::max(sh.chain_max, static_cast<int>(stages.size()));
    }
    // A stage sends the rows its upstream and its own image cover.
    int y0 = tr.bottom(), y1 = tr.y;
    std::int64_t last_sent = 0;
    for (std::size_t i = 0; i < stages.size(); ++i) {
      const auto k = static_cast<std::size_t>(stages[i]);
      const routing::Rect c = routing::intersect(image[k], tr);
      if (!c.empty()) y0 = std::min(y0, c.y), y1 = std::max(y1, c.bottom());
      const std::int64_t sent = packets_of_rows(y1 - y0, rpp);
      const double bpp =
          stage_bpp(s, static_cast<int>(stages.size()), i > 0 && i + 1 < stages.size());
      sh.widest_bpp = std::max(sh.widest_bpp, bpp);
      bytes[k] += double(std::max(0, y1 - y0)) * tr.w * bpp;
      packets[k] += sent;
      if (i > 0) sh.receives_total += last_sent;
      last_sent = sent;
      overlaps[k] += static_cast<std::int64_t>(stages.size());
      if (i > 0) link(stages[i - 1], stages[i]);
    }
    for (const std::int32_t d : r.displays(t)) {
      const auto k = static_cast<std::size_t>(d);
      shown[k] += routing::intersect(tr, shows[k]).area();
      if (stages.empty()) continue;
      link(stages.back(), d);
      if (d != stages.back()) sh.receives_total += last_sent;
      if (std::find(stages.begin(), stages.end(), d) == stages.end())
        overlaps[k] += static_cast<std::int64_t>(stages.size());
    }
  }
  sh.chain_mean = used > 0 ? chains / used : 0;
  for (std::size_t k = 0; k < image.size(); ++k) {
    std::sort(peers[k].begin(), peers[k].end());
    const auto distinct = std::unique(peers[k].begin(), peers[k].end()) - peers[k].begin();
    sh.peers_max = std::max(sh.peers_max, static_cast<int>(distinct));
    if (packets[k] > sh.packets_max || (packets[k] == sh.packets_max && bytes[k] > sh.bytes_max))
      sh.packets_max = packets[k], sh.bytes_max = bytes[k];
    sh.packets_total += packets[k];
    sh.bytes_total += bytes[k];
    sh.overlaps_max = std::max(sh.overlaps_max, overlaps[k]);
    sh.image_px_max = std::max(sh.image_px_max, image[k].area());
    sh.display_bytes_max =
        std::max(sh.display_bytes_max, static_cast<std::int64_t>(double(shown[k]) * s.display_bpp));
  }
  return sh;
}

Prediction predict(const Machine& m, const Scene& s, const LayoutShape& sh) {
  check(m);
  check(s);
  const int n = sh.ranks;
  if (n <= 0) throw Error("tw-model: N = " + std::to_string(n) + " ranks; need at least 1");
  Prediction p;
  p.ranks = n;
  p.interval_us = 1e6 / s.fps;
  // Barrier and exchange: the barrier layer's model and its choice.
  p.exchange = barrier::choose_exchange(n, m.fanout, m.net);
  const bool tree = p.exchange == barrier::ExchangeKind::tree;
  p.exchange_us = tree ? barrier::model_tree_us(n, m.fanout, m.net, m.net.record_bytes)
                       : barrier::model_dissemination_us(n, m.net, m.net.record_bytes);
  p.barrier_us = tree ? barrier::model_tree_us(n, m.fanout, m.net, 0)
                      : barrier::model_dissemination_us(n, m.net, 0);
  p.routing_us =
      (m.route_ns_per_source * n + m.route_ns_per_overlap * double(sh.overlaps_max)) / 1e3;
  // Compositing: L dt_fill + (p - 1) dt_steady; bytes / (GB/s) is ns.
  // A packet of the busiest rank: its bytes on average (the packet grid's
  // rows, its formats); the kernel's time grows with the bytes a pixel.
  const int rows = sh.packet_rows > 0 ? sh.packet_rows : packet_grid_rows(s, n);
  const double packet_px = double(rows) * std::min(s.tile, s.width);
  const double full_packet = packet_px * std::max(s.wire_bpp, sh.widest_bpp);
  const auto average = [&](double bytes, std::int64_t packets) {
    return packets > 0 && bytes > 0 ? std::min(bytes / double(packets), full_packet)
                                    : packet_px * s.wire_bpp;
  };
  const double packet_wire = average(sh.bytes_max, sh.packets_max);
  // One packet-stage of `bytes`: fill (one stage's latency) and steady (the
  // interval between packets).
  const auto stage = [&](double bytes) -> std::pair<double, double> {
    if (m.dt_us > 0) {
      const double ref = m.dt_packet_bytes > 0 ? m.dt_packet_bytes : packet_px * s.wire_bpp;
      const double dt = m.dt_fixed_us + (m.dt_us - m.dt_fixed_us) * bytes / ref;
      return {dt, dt};
    }
    const double transfer = m.net.overhead_us + bytes / m.net.bw_gbs / 1e3;
    const double compose =
        packet_px / m.compose_mpx * std::max(1.0, bytes / packet_px / s.wire_bpp);
    return {m.net.hop_us + transfer + compose, std::max(transfer, compose)};
  };
  std::tie(p.dt_fill_us, p.dt_steady_us) = stage(packet_wire);
  if (sh.packets_max > 0)
    p.compositing_us = sh.chain_max * p.dt_fill_us + double(sh.packets_max - 1) * p.dt_steady_us;
  p.stage_work_us =
      double(sh.packets_total) * stage(average(sh.bytes_total, sh.packets_total)).second;
  if (m.net.cores > 0 && n > m.net.cores) {
    // Ranks that share cores share the work: the frame cannot beat it.
    const double work = p.stage_work_us + double(sh.receives_total) * m.wake_us;
    const double shared = work / m.net.cores;
    if (shared > p.compositing_us) p.compositing_us = shared, p.shared_cores = true;
  }
  const double acquired = double(sh.image_px_max) * s.acquire_bpp;
  const double first = std::min(acquired, packet_px * s.acquire_bpp);
  p.acquisition_us = (s.acquire_cut_through ? first : acquired) / m.acquire_gbs / 1e3;
  const double display_rate = m.display_gbs > 0 ? m.display_gbs : m.net.bw_gbs;
  const double shown = double(sh.display_bytes_max) / display_rate / 1e3;
  const double last = std::min(double(sh.display_bytes_max), packet_wire) / display_rate / 1e3;
  p.display_us = s.display_cut_through ? std::max(last, shown - p.compositing_us) : shown;
  p.sync_max_us = s.vsync ? p.interval_us / 2 : 0;
  p.latency_min_us = p.exchange_us + p.routing_us + p.acquisition_us + p.compositing_us +
                     p.display_us + p.barrier_us;
  p.latency_max_us = p.latency_min_us + p.sync_max_us;
  // The serial part.
  const double render_us = s.render_ms < 0 ? p.interval_us / 2 : s.render_ms * 1e3;
  p.serial_us = p.exchange_us + p.routing_us;
  p.serial_declared_us = std::max(0.0, p.serial_us - render_us) + m.handoff_us;
  p.serial_predicted_us = p.routing_us;
  // The transport: a channel each way per peer, once as the receiver's
  // ring and once as the sender's staging; the barrier's neighbours and
  // its two tables of N records.
  // The dissemination rounds' distinct partners: r +- 2^j (mod N).
  std::vector<int> partners;
  for (int j = 0; (1 << j) < n; ++j)
    for (const int q : {(1 << j) % n, (n - (1 << j) % n) % n})
      if (q != 0) partners.push_back(q);
  std::sort(partners.begin(), partners.end());
  const int rounds_peers =
      static_cast<int>(std::unique(partners.begin(), partners.end()) - partners.begin());
  // A flat group's leader holds a queue pair to each member, beside its
  // tree neighbours among the leaders.
  const int group = barrier::model_group(n, m.net);
  const int barrier_qps =
      tree ? std::min(n - 1, (group - 1) + (n > group ? m.fanout + 1 : 0)) : rounds_peers;
  const double per_peer = 2.0 * double(m.slots) * double(slot_bytes(s.packet_bytes));
  const double tables = 2.0 * n * m.net.record_bytes;
  p.qps_mesh = (n - 1) + barrier_qps;
  p.qps_needed = sh.peers_max + barrier_qps;
  p.registered_mesh_bytes = (n - 1) * per_peer + tables;
  p.registered_needed_bytes = sh.peers_max * per_peer + tables;
  // Set-up: each connection, and its address through the bootstrap root.
  const double root_us_per_address = kAddressBytes / m.bootstrap_gbs / 1e3;
  p.connect_mesh_us =
      m.setup_fixed_us + (n - 1) * m.connect_us + double(n) * (n - 1) * root_us_per_address;
  p.connect_needed_us = m.setup_fixed_us + sh.peers_max * m.connect_us +
                        double(n) * sh.peers_max * root_us_per_address;
  return p;
}

}  // namespace tw::model
