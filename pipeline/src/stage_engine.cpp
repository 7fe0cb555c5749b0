// Stage engine: packets in, own pixels composited in, packets out.
#include "stage_engine.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <string>

#include "packet_check.hpp"
#include "tilewire/compositor/convert.hpp"
#include "tilewire/compositor/depth24.hpp"
#include "tilewire/compositor/kernels.hpp"
#include "tilewire/routing/packet.hpp"

namespace tw::pipeline {

using compositor::bytes_per_pixel;
using verbs::Status;
using verbs::status_name;

namespace {

constexpr std::size_t kOverhead = sizeof(verbs::SlotHeader) + sizeof(PacketHeader);

// Bytes of one pixel at its widest: what a tile's packet grid and buffers
// are sized by.
std::size_t pixel_bytes(const FrameWork& w) {
  return pixel_bytes(w, w.wire);
}

}  // namespace

StageEngine::StageEngine(verbs::Device& device, verbs::Bootstrap& boot, std::size_t packet_bytes,
                         std::uint32_t slots, int threads)
    : boot_(boot),
      packet_bytes_(packet_bytes),
      pool_(std::make_unique<WorkerPool>(std::max(1, threads))),
      scratch_(static_cast<std::size_t>(pool_->size())) {
  verbs::ChannelConfig cc;
  cc.slots = slots;
  cc.slot_bytes = static_cast<std::uint32_t>(std::bit_ceil(packet_bytes_ + kOverhead));
  cc.validate();
  // Each endpoint carries one channel each way: `slots` data receives, the
  // credit receives, and room for probes, aborts, the grant and the close.
  verbs::EndpointOptions eo;
  eo.recv_depth = slots + slots / cc.batch() + 8;
  eo.send_depth = std::max<std::uint32_t>(eo.send_depth, slots + 16);
  conns_ =
      std::make_unique<Connections>(device, boot, cc, eo, ConnectionLimits::from_environment());
}

StageEngine::~StageEngine() = default;

void StageEngine::tell_peers_lost(int lost) noexcept {
  // The one held responsible too: it may be alive and wrong (a layout it
  // predicted differently), and would wait for its deadline otherwise. Out
  // of band: a peer waiting for this rank's grant hears it too.
  for (int p : conns_->peers())
    (void)conns_->hub().abort(conns_->find(p)->tx, lost);  // best effort: never wait here
}

void StageEngine::check_aborted(const FrameWork& w) {
  const verbs::ChannelHub::Abort& a = conns_->hub().aborted();
  if (a.from < 0) return;
  lost_ = a.lost;
  throw Error("pipeline frame " + std::to_string(w.frame) + " on rank " +
              std::to_string(boot_.rank()) + ": peer lost: rank " + std::to_string(a.lost) +
              " was lost (" + (a.lost == boot_.rank() ? "this rank, held responsible; " : "") +
              "reported by rank " + std::to_string(a.from) + ")");
}

// The transport failed towards `peer`: the job's liveness may know the rank
// that was lost first (the peer may only have left after it: Bootstrap::blame).
void StageEngine::fail_towards(const FrameWork& w, const std::string& what, int peer) {
  const verbs::Bootstrap::Blamed b = boot_.blame(peer, what);
  fail(w, b.rank == peer ? b.why : "peer lost: " + b.why, b.rank);
}

void StageEngine::fail_for(const FrameWork& w) {
  const verbs::Completion& c = conns_->hub().error();
  fail_towards(w, verbs::describe(c), c.peer);
}

void StageEngine::fail(const FrameWork& w, const std::string& what, int peer) {
  lost_ = peer;
  if (peer >= 0) tell_peers_lost(peer);
  throw Error("pipeline frame " + std::to_string(w.frame) + " on rank " +
              std::to_string(boot_.rank()) + ": " + what +
              (peer >= 0 ? " (peer rank " + std::to_string(peer) + ")" : std::string()));
}

namespace {

// Copies the rows of one packet that fall on the display into its framebuffer
// (an empty packet leaves the background); packed rows are unpacked.
void deliver(const FrameWork& w, const Rect& tile, std::int32_t row0, std::int32_t rows,
             const std::byte* pixels, compositor::PixelFormat format) {
  if (pixels == nullptr) return;
  Framebuffer& fb = *w.framebuffer;
  const Rect band{tile.x, tile.y + row0, tile.w, rows};
  const Rect o = intersect(band, fb.rect);
  if (o.empty()) return;
  const bool packed = format == compositor::PixelFormat::rgb8_z24;
  // A last stage's rows: already rounded to the display's format, or packed.
  const std::size_t bpp = packed ? sizeof(std::uint32_t) : bytes_per_pixel(w.format);
  const auto tw = static_cast<std::size_t>(tile.w);
  const std::size_t color_bytes = static_cast<std::size_t>(rows) * tw * bpp;
  const auto fw = static_cast<std::size_t>(fb.rect.w);
  for (std::int32_t y = o.y; y < o.bottom(); ++y) {
    const std::size_t from =
        static_cast<std::size_t>(y - band.y) * tw + static_cast<std::size_t>(o.x - tile.x);
    const std::size_t to =
        static_cast<std::size_t>(y - fb.rect.y) * fw + static_cast<std::size_t>(o.x - fb.rect.x);
    if (packed) {
      compositor::depth24_unpack(
          reinterpret_cast<std::uint8_t*>(fb.color.data()) + to * 4, fb.depth.data() + to,
          reinterpret_cast<const std::uint32_t*>(pixels) + from,
          reinterpret_cast<const std::uint16_t*>(pixels + color_bytes) + from,
          static_cast<std::size_t>(o.w));
      continue;
    }
    std::memcpy(fb.color.data() + to * bpp, pixels + from * bpp,
                static_cast<std::size_t>(o.w) * bpp);
    if (w.depth) {
      std::memcpy(fb.depth.data() + to, pixels + color_bytes + from * sizeof(float),
                  static_cast<std::size_t>(o.w) * sizeof(float));
    }
  }
}

}  // namespace

PacketHeader StageEngine::header_of(const FrameWork& w, const Stage& s, int packet) noexcept {
  const std::int32_t row0 = packet * s.rows_per_packet;
  PacketHeader h;
  h.frame = w.frame;
  h.tile = static_cast<std::uint32_t>(s.route.tile);
  h.row0 = static_cast<std::uint16_t>(row0);
  h.rows = static_cast<std::uint16_t>(std::min(s.rows_per_packet, s.tile.h - row0));
  h.layout = w.layout_checksum;
  if (s.route.downstream >= 0)
    h.stage = static_cast<std::uint32_t>(s.route.position + s.route.images);
  return h;
}

bool StageEngine::send_packet(const FrameWork& w, Stage& s, int packet, int dest, Payload how,
                              const std::byte* src, compositor::PixelFormat up_format,
                              FrameStats& stats) {
  Link& l = *conns_->find(dest);
  if (!l.tx.has_credit()) return false;
  PacketHeader h = header_of(w, s, packet);
  const compositor::PixelFormat of = out_format(w, s);
  h.flags = static_cast<std::uint16_t>((how == Payload::empty ? kPacketEmpty : 0) |
                                       (s.route.downstream < 0 ? kPacketToDisplay : 0) |
                                       routing::packet_format_flags(static_cast<unsigned>(of)));
  const std::size_t bytes = how == Payload::empty
                                ? 0
                                : static_cast<std::size_t>(h.rows) *
                                      static_cast<std::size_t>(s.tile.w) * pixel_bytes(w, of);
  std::byte* slot = l.tx.staging().data();
  std::memcpy(slot, &h, sizeof(h));
  if (how == Payload::copy) std::memcpy(slot + sizeof(h), src, bytes);
  if (how == Payload::composite)  // straight into the slot: no tile-buffer copy
    produce(w, s, packet, src, up_format, packet_output(w, s, packet, slot + sizeof(h)));
  if (const Status st = l.tx.commit(h.tile, sizeof(h) + bytes); st != Status::ok)
    fail_towards(w,
                 std::string("sending a packet of tile ") + std::to_string(h.tile) + ": " +
                     std::string(status_name(st)),
                 dest);
  ++stats.packets_sent;
  stats.bytes_sent += sizeof(h) + bytes;
  stats.bytes_sent_by_format[static_cast<std::size_t>(of)] += bytes;
  if (how == Payload::empty) ++stats.empty_packets_sent;
  return true;
}

// One packet of stage `s`, from upstream (`pixels`, null when it came empty)
// or produced by a head: composite this rank's pixels in and pass it on.
void StageEngine::forward(const FrameWork& w, Stage& s, const PacketHeader& h,
                          const std::byte* pixels, compositor::PixelFormat format,
                          FrameStats& stats) {
  const int packet = h.row0 / s.rows_per_packet;
  const Rect band{s.tile.x, s.tile.y + h.row0, s.tile.w, h.rows};
  const std::int64_t own = own_pixels(w, s, band);
  const bool empty = pixels == nullptr && own == 0;
  stats.pixels_composited += static_cast<std::uint64_t>(own);
  const std::int32_t* dests = plan_.dests.data() + s.dest_begin;
  if (s.direct && !conns_->find(dests[0])->backlog() &&
      send_packet(w, s, packet, dests[0], empty ? Payload::empty : Payload::composite, pixels,
                  format, stats))
    return;
  if (s.to_framebuffer) {  // the last stage shows the whole tile itself
    if (empty) return;     // left to clear_unwritten()
    produce(w, s, packet, pixels, format, framebuffer_output(w, s, packet));
    mark_written(s.route.tile, packet);
    return;
  }
  // Through the tile buffer: several destinations, a local display, or no
  // credit downstream (the slot is released now; the packet waits here).
  const std::size_t region = static_cast<std::size_t>(s.rows_per_packet) *
                             static_cast<std::size_t>(s.tile.w) * pixel_bytes(w);
  std::byte* at = s.buffer + static_cast<std::size_t>(packet) * region;
  empty_[s.packet_base + static_cast<std::size_t>(packet)] = empty ? 1 : 0;
  if (!empty) produce(w, s, packet, pixels, format, packet_output(w, s, packet, at));
  for (std::uint32_t i = 0; i < s.dest_count; ++i) {
    const int d = dests[i];
    if (d == boot_.rank()) {
      deliver(w, s.tile, h.row0, h.rows, empty ? nullptr : at, out_format(w, s));
      if (!empty) mark_written(s.route.tile, packet);
      continue;
    }
    Link& l = *conns_->find(d);
    if (l.backlog() ||
        !send_packet(w, s, packet, d, empty ? Payload::empty : Payload::copy, at, format, stats)) {
      l.pending.push_back(PendingPacket{static_cast<std::int32_t>(&s - stages_.data()), packet});
      ++pending_;
      ++stats.deferred_packets;
    }
  }
}

void StageEngine::on_display_packet(const FrameWork& w, const PacketHeader& h,
                                    const std::byte* pixels, compositor::PixelFormat format) {
  ++display_received_[static_cast<std::size_t>(plan_.display_of_tile[h.tile])];
  --expected_;
  const Rect tile = w.layout->tile_rect(static_cast<std::int32_t>(h.tile));
  deliver(w, tile, h.row0, h.rows, pixels, format);
  if (pixels != nullptr)
    mark_written(static_cast<std::int32_t>(h.tile),
                 h.row0 / rows_per_packet(packet_bytes_, tile.w, pixel_bytes(w)));
}

bool StageEngine::pump_receivers(const FrameWork& w, FrameStats& stats) {
  bool any = false;
  for (int p : conns_->peers()) {
    Link& l = *conns_->find(p);
    while (auto m = l.rx.peek()) {
      any = true;
      stats.bytes_received += m->payload.size();
      PacketView v;
      if (std::string why = check_packet(w, m->payload, v); !why.empty()) fail(w, why, p);
      const PacketHeader& h = v.header;
      const bool empty = v.empty, to_display = v.to_display;
      const compositor::PixelFormat format = v.format;
      const std::byte* pixels = v.pixels;
      if (to_display) {
        const std::int32_t di = plan_.display_of_tile[h.tile];
        if (di < 0 || w.routes->display_tiles[static_cast<std::size_t>(di)].tail != p)
          fail(w, "an unexpected display packet for tile " + std::to_string(h.tile), p);
        on_display_packet(w, h, pixels, format);
      } else {
        std::int32_t si = plan_.stage_of_tile[h.tile];
        while (si >= 0 && stages_[static_cast<std::size_t>(si)].route.position !=
                              static_cast<std::int32_t>(h.stage))
          si = stages_[static_cast<std::size_t>(si)].next_in_tile;
        if (si < 0 || stages_[static_cast<std::size_t>(si)].route.upstream != p)
          fail(w,
               "an unexpected packet for tile " + std::to_string(h.tile) + " stage " +
                   std::to_string(h.stage) + " (not our upstream there)",
               p);
        Stage& s = stages_[static_cast<std::size_t>(si)];
        if (!empty && format != w.format && format != s.wire)
          fail(w,
               "a packet for tile " + std::to_string(h.tile) + " in " +
                   std::string(compositor::format_name(format)) + " (the tile travels in " +
                   std::string(compositor::format_name(s.wire)) + ")",
               p);
        if (h.row0 % s.rows_per_packet != 0 || s.received >= s.packets)
          fail(w, "a packet out of the tile's packet grid for tile " + std::to_string(h.tile), p);
        ++s.received;
        --expected_;
        forward(w, s, h, pixels, format, stats);
      }
      if (const Status st = l.rx.release(); st != Status::ok)
        fail_towards(w, "returning credit: " + std::string(status_name(st)), p);
    }
    if (l.rx.corrupt()) fail(w, "a slot with the wrong sequence number arrived", p);
  }
  return any;
}

bool StageEngine::pump_sends(const FrameWork& w, FrameStats& stats) {
  bool any = false;
  const std::size_t px = pixel_bytes(w);
  // Backlogs first: they are older than anything a head could produce.
  for (int p : conns_->peers()) {
    Link& l = *conns_->find(p);
    while (l.backlog()) {
      const PendingPacket& pd = l.pending[l.head];
      Stage& s = stages_[static_cast<std::size_t>(pd.stage)];
      const std::size_t region =
          static_cast<std::size_t>(s.rows_per_packet) * static_cast<std::size_t>(s.tile.w) * px;
      const bool empty = empty_[s.packet_base + static_cast<std::size_t>(pd.packet)] != 0;
      if (!send_packet(w, s, pd.packet, p, empty ? Payload::empty : Payload::copy,
                       s.buffer + static_cast<std::size_t>(pd.packet) * region, w.format, stats))
        break;
      ++l.head;
      --pending_;
      any = true;
    }
    if (!l.backlog()) l.pending.clear(), l.head = 0;
  }
  // Heads produce lazily, as credit allows.
  for (std::size_t i = 0; i < heads_.size();) {
    Stage& s = stages_[static_cast<std::size_t>(heads_[i])];
    while (s.produced < s.packets) {
      const PacketHeader h = header_of(w, s, s.produced);
      if (s.direct) {
        Link& l = *conns_->find(plan_.dests[s.dest_begin]);
        if (l.backlog() || !l.tx.has_credit()) break;
      }
      // A head's packets are its own pixels over background: produced like a
      // packet that arrived empty.
      forward(w, s, h, nullptr, w.format, stats);
      ++s.produced;
      --to_produce_;
      any = true;
    }
    if (s.produced == s.packets) {
      heads_[i] = heads_.back();
      heads_.pop_back();
    } else {
      ++i;
    }
  }
  return any;
}

void StageEngine::mark_written(std::int32_t tile, int packet) noexcept {
  const std::int32_t di = plan_.display_of_tile[static_cast<std::size_t>(tile)];
  if (di >= 0)
    written_[plan_.display_packet_base[static_cast<std::size_t>(di)] +
             static_cast<std::size_t>(packet)] = 1;
}

// The framebuffer is not cleared up front (a full-frame memset is as costly
// as a composite pass): whatever no packet wrote this frame becomes
// background now. A tile that no packet wrote this frame or the last one
// is background already and is left alone, so an empty frame, or a scene
// that leaves most tiles empty, costs nearly nothing here.
void StageEngine::clear_unwritten(const FrameWork& w) {
  Framebuffer& fb = *w.framebuffer;
  const Layout& layout = *w.layout;
  const std::size_t bpp = bytes_per_pixel(w.format), px = pixel_bytes(w);
  const auto clear_rows = [&](const Rect& r) {
    const Rect c = intersect(r, fb.rect);
    for (std::int32_t y = c.y; y < c.bottom(); ++y) {
      const std::size_t at =
          static_cast<std::size_t>(y - fb.rect.y) * static_cast<std::size_t>(fb.rect.w) +
          static_cast<std::size_t>(c.x - fb.rect.x);
      std::memset(fb.color.data() + at * bpp, 0, static_cast<std::size_t>(c.w) * bpp);
      if (!fb.depth.empty()) std::fill_n(fb.depth.data() + at, c.w, INFINITY);
    }
  };
  if (!framebuffer_known_ || tile_dirty_.size() != static_cast<std::size_t>(layout.tile_count()))
    tile_dirty_.assign(static_cast<std::size_t>(layout.tile_count()), 1);
  const Layout::TileSpan sp = layout.tiles_of(fb.rect);
  for (std::int32_t ty = sp.ty0; ty < sp.ty1; ++ty)
    for (std::int32_t tx = sp.tx0; tx < sp.tx1; ++tx) {
      const std::int32_t t = ty * layout.tiles_x() + tx;
      std::uint8_t& dirty = tile_dirty_[static_cast<std::size_t>(t)];
      const Rect tile = layout.tile_rect(t);
      const std::int32_t di = plan_.display_of_tile[static_cast<std::size_t>(t)];
      const std::uint32_t packets =
          di < 0 ? 0 : plan_.display_packets[static_cast<std::size_t>(di)];
      const std::uint8_t* wrote =
          di < 0 ? nullptr
                 : written_.data() + plan_.display_packet_base[static_cast<std::size_t>(di)];
      const bool any = wrote != nullptr && std::find(wrote, wrote + packets, 1) != wrote + packets;
      if (!any) {
        if (dirty != 0) clear_rows(tile);
        dirty = 0;
        continue;
      }
      const std::int32_t rpp = rows_per_packet(packet_bytes_, tile.w, px);
      for (std::uint32_t k = 0; k < packets; ++k)
        if (wrote[k] == 0)
          clear_rows(Rect{tile.x, tile.y + static_cast<std::int32_t>(k) * rpp, tile.w,
                          std::min(rpp, tile.h - static_cast<std::int32_t>(k) * rpp)});
      dirty = 1;
    }
  framebuffer_known_ = true;
}

// What the frame still waits for, and from which rank (-1: nothing), for the
// deadline's error and the lost rank it names.
StageEngine::Awaited StageEngine::awaited(const FrameWork& w) const {
  for (const Stage& s : stages_)
    if (s.route.upstream >= 0 && s.received < s.packets)
      return {s.route.upstream, "tile " + std::to_string(s.route.tile) + ": " +
                                    std::to_string(s.received) + " of " +
                                    std::to_string(s.packets) + " packets from rank " +
                                    std::to_string(s.route.upstream)};
  for (std::size_t i = 0; i < w.routes->display_tiles.size(); ++i) {
    const DisplayTile& d = w.routes->display_tiles[i];
    if (d.tail != boot_.rank() && display_received_[i] < plan_.display_packets[i])
      return {d.tail, "display tile " + std::to_string(d.tile) + ": " +
                          std::to_string(display_received_[i]) + " of " +
                          std::to_string(plan_.display_packets[i]) + " packets from rank " +
                          std::to_string(d.tail)};
  }
  for (int p : conns_->peers()) {
    const Link& l = *conns_->find(p);
    if (!l.grant_checked) return {p, "the grant of rank " + std::to_string(p) + " for this frame"};
    if (l.backlog())
      return {p, "credit from rank " + std::to_string(p) + " for " +
                     std::to_string(l.pending.size() - l.head) + " packets"};
  }
  return {-1, "nothing"};
}

// The ranks this frame's routes exchange packets with: downstream and
// display ranks (plan_.dests), upstream ranks and the tails of the tiles
// shown here. The relation is symmetric (both ends read it off the same
// layout).
void StageEngine::frame_peers(const LocalRoutes& routes, int me) {
  peers_.clear();
  for (const std::int32_t d : plan_.dests)
    if (d != me) peers_.push_back(d);
  for (const StageRoute& r : routes.stages)
    if (r.upstream >= 0 && r.upstream != me) peers_.push_back(r.upstream);
  for (const DisplayTile& d : routes.display_tiles)
    if (d.tail >= 0 && d.tail != me) peers_.push_back(d.tail);
  std::sort(peers_.begin(), peers_.end());
  peers_.erase(std::unique(peers_.begin(), peers_.end()), peers_.end());
}

void StageEngine::prepare_links(std::uint32_t frame, Deadline deadline) {
  const std::int64_t t0 = now_ns();
  const std::uint64_t before = conns_->connects();
  try {
    conns_->prepare(peers_, frame, deadline);
    connect_ns_ = now_ns() - t0;
    peers_connected_ = static_cast<std::uint32_t>(conns_->connects() - before);
  } catch (const Error& e) {
    lost_ = boot_.lost_rank();
    throw Error("pipeline frame " + std::to_string(frame) + " on rank " +
                std::to_string(boot_.rank()) + ": " + e.what());
  }
}

void StageEngine::connect_ahead(const Layout& layout, const LocalRoutes& routes,
                                std::uint32_t frame, std::size_t pixel_bytes,
                                std::uint32_t layout_checksum, Deadline deadline) {
  lost_ = -1;
  connected_ahead_ = false;
  // run() plans the frame again with its framebuffer (the packet counts
  // are the same).
  plan_frame(layout, routes, boot_.rank(), packet_bytes_, pixel_bytes, nullptr, plan_);
  frame_peers(routes, boot_.rank());
  prepare_links(frame, deadline);
  grant_receives(routes, frame, layout_checksum);
  connected_ahead_ = true;
  ahead_frame_ = frame;
}

void StageEngine::run(const FrameWork& w, FrameStats& stats, Deadline deadline) {
  const Layout& layout = *w.layout;
  const LocalRoutes& routes = *w.routes;
  const int me = boot_.rank();
  const std::size_t px = pixel_bytes(w);

  lost_ = -1;
  // Until this frame ends well, its framebuffer writes are not tracked.
  const bool known = framebuffer_known_;
  framebuffer_known_ = false;
  plan_frame(layout, routes, me, packet_bytes_, px,
             w.framebuffer != nullptr ? &w.framebuffer->rect : nullptr, plan_);
  stats.connected_ahead = connected_ahead_ && ahead_frame_ == w.frame;
  if (!stats.connected_ahead) {
    frame_peers(routes, me);
    prepare_links(w.frame, deadline);
    grant_receives(routes, w.frame, w.layout_checksum);
  }
  connected_ahead_ = false;
  stats.connect_ns = connect_ns_;
  stats.peers_connected = peers_connected_;
  if (w.wire != w.format) {  // grow once, then keep their capacity
    const std::size_t row = static_cast<std::size_t>(layout.tile_width) * bytes_per_pixel(w.wire);
    for (Scratch& sc : scratch_)
      for (auto* v : {&sc.widened, &sc.upstream_row, &sc.wide_row})
        if (v->size() < row) v->resize(row);
  }
  if (routes.stage_images.size() > routes.stages.size()) {  // a stage of several images
    const auto tw = static_cast<std::size_t>(layout.tile_width);
    const std::size_t row = tw * bytes_per_pixel(w.wire);
    for (Scratch& sc : scratch_) {
      for (auto* v : {&sc.row, &sc.row_out})
        if (v->size() < row) v->resize(row);
      for (auto* v : {&sc.row_depth, &sc.row_out_depth})
        if (v->size() < tw) v->resize(tw);
    }
  }
  if (w.user != nullptr) {
    const auto tw = static_cast<std::size_t>(layout.tile_width);
    for (Scratch& sc : scratch_) {
      if (sc.background.size() < tw * bytes_per_pixel(w.format))
        sc.background.assign(tw * bytes_per_pixel(w.format), std::byte{0});
      if (sc.background_depth.size() < tw) sc.background_depth.assign(tw, INFINITY);
    }
  }
  stages_.clear();
  for (std::size_t i = 0; i < plan_.stages.size(); ++i) {
    Stage s;
    static_cast<StagePlan&>(s) = plan_.stages[i];
    s.wire = i < w.stage_wire.size() ? w.stage_wire[i] : w.wire;
    stages_.push_back(s);
  }
  heads_.assign(plan_.heads.begin(), plan_.heads.end());
  expected_ = plan_.expected;
  to_produce_ = plan_.to_produce;
  pending_ = 0;
  empty_.assign(plan_.stage_packets, 0);
  if (plan_.buffer_bytes > buffers_bytes_) {
    buffers_ = std::make_unique_for_overwrite<std::byte[]>(plan_.buffer_bytes);
    buffers_bytes_ = plan_.buffer_bytes;
  }
  for (Stage& s : stages_)
    s.buffer = buffers_.get() + s.buffer_offset;
  display_received_.assign(routes.display_tiles.size(), 0);
  written_.assign(plan_.display_total, 0);
  stats.stages = static_cast<std::uint32_t>(stages_.size());
  stats.display_tiles = static_cast<std::uint32_t>(routes.display_tiles.size());

  // The progress loop.
  std::int64_t last_probe = 0;
  // Until every peer's grant has been checked too: a peer that expects
  // packets this rank's routes do not send must hear so, not wait.
  while (expected_ > 0 || to_produce_ > 0 || pending_ > 0 || unchecked_ > 0) {
    if (const Status st = conns_->hub().progress(); st != Status::ok) fail_for(w);
    check_aborted(w);
    // A grant checked is progress too: it may have been the frame's last
    // event (a connected peer with nothing to send), and waiting then would
    // sleep a whole slice for nothing.
    bool progressed = unchecked_ > 0 && check_grants(w);
    progressed = pump_receivers(w, stats) || progressed;
    progressed = pump_sends(w, stats) || progressed;
    if (progressed) continue;
    const Deadline slice = Deadline::after(verbs::kLivenessSlice);
    const Status st = conns_->hub().wait(slice.at_ns() < deadline.at_ns() ? slice : deadline);
    if (st == Status::ok) continue;
    ++stats.idle_waits;
    if (st != Status::timeout) fail_for(w);
    // A rank the job's liveness knows lost (rxe reports no error for it).
    if (const int lost = boot_.lost_rank(); lost >= 0)
      fail(w, "peer lost: " + boot_.lost_reason(), lost);
    if (deadline.expired()) {
      const Awaited a = awaited(w);
      fail(w, "deadline passed waiting for " + a.what, a.peer);
    }
    // Nothing for a probe interval: probe every peer; a dead one fails its probe.
    const std::int64_t now = now_ns();
    if (now - last_probe < std::chrono::nanoseconds(verbs::kProbeInterval).count()) continue;
    last_probe = now;
    for (int p : conns_->peers()) {
      const Status ps = conns_->hub().probe(conns_->find(p)->tx);
      if (ps != Status::ok && ps != Status::busy)
        fail_towards(w, "liveness probe failed: " + std::string(status_name(ps)), p);
    }
  }
  for (Scratch& sc : scratch_) {
    stats.depth24_inexact += sc.depth24_inexact;
    sc.depth24_inexact = 0;
  }
  if (w.framebuffer != nullptr) {
    framebuffer_known_ = known;
    clear_unwritten(w);
  }
}

}  // namespace tw::pipeline
