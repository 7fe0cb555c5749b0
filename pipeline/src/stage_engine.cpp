// Stage engine: packets in, own pixels composited in, packets out.
#include "stage_engine.hpp"

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <string>

#include "tilewire/compositor/kernels.hpp"
#include "tilewire/pipeline/packet.hpp"

namespace tw::pipeline {

using compositor::bytes_per_pixel;
using compositor::Operator;
using verbs::Status;
using verbs::status_name;

struct StageEngine::Pending {
  std::int32_t stage = 0;
  std::int32_t packet = 0;
};

struct StageEngine::Link {
  Link(verbs::Device& d, verbs::Endpoint& e, const verbs::ChannelConfig& c)
      : tx(d, e, c), rx(d, e, c) {}
  verbs::ChannelSender tx;
  verbs::ChannelReceiver rx;
  std::vector<Pending> pending;  // packets waiting for credit, oldest first from `head`
  std::size_t head = 0;
  bool backlog() const noexcept { return head < pending.size(); }
};

struct StageEngine::Stage {
  StageRoute route;
  Rect tile;
  std::int32_t rows_per_packet = 1;
  std::int32_t packets = 0;
  std::int32_t produced = 0;  // head stages: packets produced so far
  std::int32_t received = 0;  // other stages: packets received so far
  std::uint32_t dest_begin = 0, dest_count = 0;
  std::size_t packet_base = 0;  // index of packet 0 in empty_
  std::byte* buffer = nullptr;  // packets back to back, each in wire layout
  bool direct = false;          // one remote destination: produce straight into its slot
};

namespace {

constexpr std::size_t kOverhead = sizeof(verbs::SlotHeader) + sizeof(PacketHeader);

std::size_t pixel_bytes(const FrameWork& w) {
  return bytes_per_pixel(w.format) + (w.op == Operator::depth ? sizeof(float) : 0);
}

// Rows per packet of a tile `tile_w` wide: as many whole rows as fit.
std::int32_t rows_per_packet(std::size_t packet_bytes, std::int32_t tile_w, std::size_t px) {
  const std::size_t row = static_cast<std::size_t>(tile_w) * px;
  return static_cast<std::int32_t>(std::max<std::size_t>(1, packet_bytes / row));
}

}  // namespace

StageEngine::StageEngine(verbs::Device& device, verbs::Bootstrap& boot, std::size_t packet_bytes,
                         std::uint32_t slots)
    : device_(device), boot_(boot), packet_bytes_(packet_bytes) {
  verbs::ChannelConfig cc;
  cc.slots = slots;
  cc.slot_bytes = static_cast<std::uint32_t>(std::bit_ceil(packet_bytes_ + kOverhead));
  cc.validate();
  const int peers = boot.size() - 1;
  cq_ = device.create_completion_queue(peers * static_cast<int>(2 * slots + 16) + 64);
  mesh_ = std::make_unique<verbs::Mesh>(device, *cq_, boot, verbs::Mesh::all_peers(boot));
  hub_ = std::make_unique<verbs::ChannelHub>(*cq_);
  links_.resize(static_cast<std::size_t>(boot.size()));
  std::vector<verbs::Blob> rx_blobs(links_.size()), tx_blobs(links_.size());
  for (int p : mesh_->peers()) {
    auto& l = links_[static_cast<std::size_t>(p)];
    l = std::make_unique<Link>(device, mesh_->to(p), cc);
    rx_blobs[static_cast<std::size_t>(p)] = l->rx.blob();
    tx_blobs[static_cast<std::size_t>(p)] = l->tx.blob();
  }
  // Our receiver's ring goes to the peer's sender, our sender's credit word
  // to the peer's receiver.
  const auto rings = boot.alltoall(rx_blobs);
  const auto credit_words = boot.alltoall(tx_blobs);
  for (int p : mesh_->peers()) {
    auto& l = *links_[static_cast<std::size_t>(p)];
    l.tx.connect(rings[static_cast<std::size_t>(p)]);
    l.rx.connect(credit_words[static_cast<std::size_t>(p)]);
    hub_->attach(l.tx);
    hub_->attach(l.rx);
  }
  boot.barrier();  // every receive is posted before anyone sends
}

StageEngine::~StageEngine() = default;

void StageEngine::tell_peers_lost(const FrameWork& w, int lost) noexcept {
  for (int p : mesh_->peers()) {
    Link& l = *links_[static_cast<std::size_t>(p)];
    if (p == lost || !l.tx.has_credit()) continue;  // best effort: never wait here
    PacketHeader h;
    h.frame = w.frame;
    h.tile = static_cast<std::uint32_t>(lost);
    h.flags = kPacketAbort;
    std::memcpy(l.tx.staging().data(), &h, sizeof(h));
    (void)l.tx.commit(0, sizeof(h));
  }
}

void StageEngine::fail(const FrameWork& w, const std::string& what, int peer) {
  lost_ = peer;
  if (peer >= 0) tell_peers_lost(w, peer);
  throw Error("pipeline frame " + std::to_string(w.frame) + " on rank " +
              std::to_string(boot_.rank()) + ": " + what +
              (peer >= 0 ? " (peer rank " + std::to_string(peer) + ")" : std::string()));
}

// Fills one packet in wire layout at `out` (colour rows, then depth rows):
// the upstream pixels (or background) with this rank's pixels composited in.
void StageEngine::produce(const FrameWork& w, Stage& s, int packet, const std::byte* upstream,
                          std::byte* out) const {
  const std::int32_t row0 = packet * s.rows_per_packet;
  const std::int32_t rows = std::min(s.rows_per_packet, s.tile.h - row0);
  const std::size_t bpp = bytes_per_pixel(w.format);
  const auto tw = static_cast<std::size_t>(s.tile.w);
  const std::size_t color_bytes = static_cast<std::size_t>(rows) * tw * bpp;
  const bool depth = w.op == Operator::depth;
  const std::size_t total = color_bytes + (depth ? static_cast<std::size_t>(rows) * tw * 4 : 0);
  float* out_depth = depth ? reinterpret_cast<float*>(out + color_bytes) : nullptr;
  if (upstream != nullptr) {
    std::memcpy(out, upstream, total);
  } else {
    std::memset(out, 0, color_bytes);
    if (depth) std::fill_n(out_depth, static_cast<std::size_t>(rows) * tw, INFINITY);
  }
  const Rect band{s.tile.x, s.tile.y + row0, s.tile.w, rows};
  const Rect o = intersect(band, w.declared);
  if (o.empty()) return;
  const SourceImage& img = *w.image;
  const std::size_t stride = img.row_bytes();
  for (std::int32_t y = o.y; y < o.bottom(); ++y) {
    const std::size_t at = static_cast<std::size_t>(y - band.y) * tw +
                           static_cast<std::size_t>(o.x - s.tile.x);
    const auto* src = static_cast<const std::byte*>(img.color) +
                      static_cast<std::size_t>(y - img.y) * stride +
                      static_cast<std::size_t>(o.x - img.x) * bpp;
    const float* src_depth =
        depth ? img.depth + static_cast<std::size_t>(y - img.y) * static_cast<std::size_t>(img.width) +
                    static_cast<std::size_t>(o.x - img.x)
              : nullptr;
    compositor::composite(w.op, w.format, out + at * bpp, depth ? out_depth + at : nullptr, src,
                          src_depth, static_cast<std::size_t>(o.w));
  }
}

namespace {

// Copies the rows of one packet that fall on the display into its framebuffer
// (an empty packet leaves the background).
void deliver(const FrameWork& w, const Rect& tile, std::int32_t row0, std::int32_t rows,
             const std::byte* pixels) {
  if (pixels == nullptr) return;
  Framebuffer& fb = *w.framebuffer;
  const Rect band{tile.x, tile.y + row0, tile.w, rows};
  const Rect o = intersect(band, fb.rect);
  if (o.empty()) return;
  const std::size_t bpp = bytes_per_pixel(w.format);
  const auto tw = static_cast<std::size_t>(tile.w);
  const std::size_t color_bytes = static_cast<std::size_t>(rows) * tw * bpp;
  const auto fw = static_cast<std::size_t>(fb.rect.w);
  for (std::int32_t y = o.y; y < o.bottom(); ++y) {
    const std::size_t from = static_cast<std::size_t>(y - band.y) * tw + static_cast<std::size_t>(o.x - tile.x);
    const std::size_t to = static_cast<std::size_t>(y - fb.rect.y) * fw + static_cast<std::size_t>(o.x - fb.rect.x);
    std::memcpy(fb.color.data() + to * bpp, pixels + from * bpp, static_cast<std::size_t>(o.w) * bpp);
    if (w.op == Operator::depth) {
      std::memcpy(fb.depth.data() + to, pixels + color_bytes + from * sizeof(float),
                  static_cast<std::size_t>(o.w) * sizeof(float));
    }
  }
}

}  // namespace

// Sends packet `packet` of stage `s` from its tile buffer (or as an empty
// header) when `dest` has credit; false when it must wait.
bool StageEngine::send_packet(const FrameWork& w, Stage& s, int packet, int dest,
                              const std::byte* from, FrameStats& stats) {
  Link& l = *links_[static_cast<std::size_t>(dest)];
  if (!l.tx.has_credit()) return false;
  const std::int32_t row0 = packet * s.rows_per_packet;
  const std::int32_t rows = std::min(s.rows_per_packet, s.tile.h - row0);
  PacketHeader h;
  h.frame = w.frame;
  h.tile = static_cast<std::uint32_t>(s.route.tile);
  h.row0 = static_cast<std::uint16_t>(row0);
  h.rows = static_cast<std::uint16_t>(rows);
  h.flags = static_cast<std::uint16_t>((from == nullptr ? kPacketEmpty : 0) |
                                       (s.route.downstream < 0 ? kPacketToDisplay : 0));
  const std::size_t bytes =
      from == nullptr ? 0 : static_cast<std::size_t>(rows) * static_cast<std::size_t>(s.tile.w) * pixel_bytes(w);
  std::byte* slot = l.tx.staging().data();
  std::memcpy(slot, &h, sizeof(h));
  if (bytes != 0) std::memcpy(slot + sizeof(h), from, bytes);
  if (const Status st = l.tx.commit(h.tile, sizeof(h) + bytes); st != Status::ok)
    fail(w, std::string("sending a packet of tile ") + std::to_string(h.tile) + ": " +
                std::string(status_name(st)), dest);
  ++stats.packets_sent;
  stats.bytes_sent += sizeof(h) + bytes;
  if (from == nullptr) ++stats.empty_packets_sent;
  return true;
}

// One packet of stage `s`, from upstream (`pixels`, null when it came empty)
// or produced by a head: composite this rank's pixels in and pass it on.
void StageEngine::forward(const FrameWork& w, Stage& s, const PacketHeader& h,
                          const std::byte* pixels, FrameStats& stats) {
  const int packet = h.row0 / s.rows_per_packet;
  const Rect band{s.tile.x, s.tile.y + h.row0, s.tile.w, h.rows};
  const bool empty = pixels == nullptr && intersect(band, w.declared).empty();
  const std::int32_t* dests = dests_.data() + s.dest_begin;
  if (s.direct) {
    Link& l = *links_[static_cast<std::size_t>(dests[0])];
    if (!l.backlog() && l.tx.has_credit()) {
      if (empty) {
        send_packet(w, s, packet, dests[0], nullptr, stats);
        return;
      }
      // Composite straight into the downstream slot: no tile-buffer copy.
      std::byte* slot = l.tx.staging().data();
      produce(w, s, packet, pixels, slot + sizeof(PacketHeader));
      PacketHeader out = h;
      out.flags = static_cast<std::uint16_t>(s.route.downstream < 0 ? kPacketToDisplay : 0);
      std::memcpy(slot, &out, sizeof(out));
      const std::size_t bytes = static_cast<std::size_t>(h.rows) * static_cast<std::size_t>(s.tile.w) * pixel_bytes(w);
      if (const Status st = l.tx.commit(out.tile, sizeof(out) + bytes); st != Status::ok)
        fail(w, "sending a packet of tile " + std::to_string(out.tile) + ": " + std::string(status_name(st)), dests[0]);
      ++stats.packets_sent;
      stats.bytes_sent += sizeof(out) + bytes;
      return;
    }
  }
  // Through the tile buffer: several destinations, a local display, or no
  // credit downstream (the slot is released now; the packet waits here).
  const std::size_t region = static_cast<std::size_t>(s.rows_per_packet) *
                             static_cast<std::size_t>(s.tile.w) * pixel_bytes(w);
  std::byte* at = s.buffer + static_cast<std::size_t>(packet) * region;
  empty_[s.packet_base + static_cast<std::size_t>(packet)] = empty ? 1 : 0;
  if (!empty) produce(w, s, packet, pixels, at);
  for (std::uint32_t i = 0; i < s.dest_count; ++i) {
    const int d = dests[i];
    if (d == boot_.rank()) {
      deliver(w, s.tile, h.row0, h.rows, empty ? nullptr : at);
      continue;
    }
    Link& l = *links_[static_cast<std::size_t>(d)];
    if (l.backlog() || !send_packet(w, s, packet, d, empty ? nullptr : at, stats)) {
      l.pending.push_back(Pending{static_cast<std::int32_t>(&s - stages_.data()), packet});
      ++pending_;
      ++stats.deferred_packets;
    }
  }
}

void StageEngine::on_display_packet(const FrameWork& w, const PacketHeader& h,
                                    const std::byte* pixels) {
  ++display_received_[static_cast<std::size_t>(display_of_tile_[h.tile])];
  --expected_;
  deliver(w, w.layout->tile_rect(static_cast<std::int32_t>(h.tile)), h.row0, h.rows, pixels);
}

bool StageEngine::pump_receivers(const FrameWork& w, FrameStats& stats) {
  bool any = false;
  const std::size_t px = pixel_bytes(w);
  for (int p : mesh_->peers()) {
    Link& l = *links_[static_cast<std::size_t>(p)];
    while (auto m = l.rx.peek()) {
      any = true;
      PacketHeader h;
      if (m->payload.size() < sizeof(h)) fail(w, "a packet shorter than its header arrived", p);
      std::memcpy(&h, m->payload.data(), sizeof(h));
      if ((h.flags & kPacketAbort) != 0) {
        const int lost = static_cast<int>(h.tile);
        lost_ = lost;
        throw Error("pipeline frame " + std::to_string(w.frame) + " on rank " +
                    std::to_string(boot_.rank()) + ": rank " + std::to_string(lost) +
                    " was lost (reported by rank " + std::to_string(p) + ")");
      }
      if (h.version != kPacketVersion)
        fail(w, "a packet of version " + std::to_string(h.version) + " arrived (this build speaks " +
                    std::to_string(kPacketVersion) + ")", p);
      if (h.frame != w.frame)
        fail(w, "a packet of frame " + std::to_string(h.frame) + " arrived", p);
      if (h.tile >= static_cast<std::uint32_t>(w.layout->tile_count()))
        fail(w, "a packet for tile " + std::to_string(h.tile) + " (the layout has " +
                    std::to_string(w.layout->tile_count()) + ")", p);
      const Rect tile = w.layout->tile_rect(static_cast<std::int32_t>(h.tile));
      const bool empty = (h.flags & kPacketEmpty) != 0;
      const std::size_t want = empty ? 0 : static_cast<std::size_t>(h.rows) * static_cast<std::size_t>(tile.w) * px;
      if (h.rows == 0 || h.row0 + h.rows > tile.h || m->payload.size() != sizeof(h) + want)
        fail(w, "a malformed packet for tile " + std::to_string(h.tile) + " (rows " +
                    std::to_string(h.row0) + "+" + std::to_string(h.rows) + ", " +
                    std::to_string(m->payload.size()) + " bytes)", p);
      const std::byte* pixels = empty ? nullptr : m->payload.data() + sizeof(h);
      if ((h.flags & kPacketToDisplay) != 0) {
        const std::int32_t di = display_of_tile_[h.tile];
        if (di < 0 || w.routes->display_tiles[static_cast<std::size_t>(di)].tail != p)
          fail(w, "an unexpected display packet for tile " + std::to_string(h.tile), p);
        on_display_packet(w, h, pixels);
      } else {
        const std::int32_t si = stage_of_tile_[h.tile];
        if (si < 0 || stages_[static_cast<std::size_t>(si)].route.upstream != p)
          fail(w, "an unexpected packet for tile " + std::to_string(h.tile) + " (not our upstream there)", p);
        Stage& s = stages_[static_cast<std::size_t>(si)];
        if (h.row0 % s.rows_per_packet != 0 || s.received >= s.packets)
          fail(w, "a packet out of the tile's packet grid for tile " + std::to_string(h.tile), p);
        ++s.received;
        --expected_;
        forward(w, s, h, pixels, stats);
      }
      if (const Status st = l.rx.release(); st != Status::ok)
        fail(w, "returning credit: " + std::string(status_name(st)), p);
    }
    if (l.rx.corrupt()) fail(w, "a slot with the wrong sequence number arrived", p);
  }
  return any;
}

bool StageEngine::pump_sends(const FrameWork& w, FrameStats& stats) {
  bool any = false;
  const std::size_t px = pixel_bytes(w);
  // Backlogs first: they are older than anything a head could produce.
  for (int p : mesh_->peers()) {
    Link& l = *links_[static_cast<std::size_t>(p)];
    while (l.backlog()) {
      const Pending& pd = l.pending[l.head];
      Stage& s = stages_[static_cast<std::size_t>(pd.stage)];
      const std::size_t region = static_cast<std::size_t>(s.rows_per_packet) * static_cast<std::size_t>(s.tile.w) * px;
      const bool empty = empty_[s.packet_base + static_cast<std::size_t>(pd.packet)] != 0;
      if (!send_packet(w, s, pd.packet, p, empty ? nullptr : s.buffer + static_cast<std::size_t>(pd.packet) * region, stats))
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
      const std::int32_t row0 = s.produced * s.rows_per_packet;
      const std::int32_t rows = std::min(s.rows_per_packet, s.tile.h - row0);
      PacketHeader h;
      h.frame = w.frame;
      h.tile = static_cast<std::uint32_t>(s.route.tile);
      h.row0 = static_cast<std::uint16_t>(row0);
      h.rows = static_cast<std::uint16_t>(rows);
      if (s.direct) {
        Link& l = *links_[static_cast<std::size_t>(dests_[s.dest_begin])];
        if (l.backlog() || !l.tx.has_credit()) break;
      }
      // A head's packets are its own pixels over background: produced like a
      // packet that arrived empty.
      forward(w, s, h, nullptr, stats);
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

int StageEngine::awaited_peer(const FrameWork& w) const {
  for (const Stage& s : stages_)
    if (s.route.upstream >= 0 && s.received < s.packets) return s.route.upstream;
  for (std::size_t i = 0; i < w.routes->display_tiles.size(); ++i) {
    const DisplayTile& d = w.routes->display_tiles[i];
    if (d.tail != boot_.rank() && display_received_[i] < display_packets_[i]) return d.tail;
  }
  for (int p : mesh_->peers())
    if (links_[static_cast<std::size_t>(p)]->backlog()) return p;
  return -1;
}

std::string StageEngine::waiting_for(const FrameWork& w) const {
  for (const Stage& s : stages_)
    if (s.route.upstream >= 0 && s.received < s.packets)
      return "tile " + std::to_string(s.route.tile) + ": " + std::to_string(s.received) + " of " +
             std::to_string(s.packets) + " packets from rank " + std::to_string(s.route.upstream);
  for (std::size_t i = 0; i < w.routes->display_tiles.size(); ++i) {
    const DisplayTile& d = w.routes->display_tiles[i];
    if (d.tail != boot_.rank() && display_received_[i] < display_packets_[i])
      return "display tile " + std::to_string(d.tile) + ": " + std::to_string(display_received_[i]) +
             " of " + std::to_string(display_packets_[i]) + " packets from rank " + std::to_string(d.tail);
  }
  for (int p : mesh_->peers())
    if (links_[static_cast<std::size_t>(p)]->backlog())
      return "credit from rank " + std::to_string(p) + " for " +
             std::to_string(links_[static_cast<std::size_t>(p)]->pending.size() - links_[static_cast<std::size_t>(p)]->head) +
             " packets";
  return "nothing";
}

void StageEngine::run(const FrameWork& w, FrameStats& stats, Deadline deadline) {
  const Layout& layout = *w.layout;
  const LocalRoutes& routes = *w.routes;
  const int me = boot_.rank();
  const std::size_t px = pixel_bytes(w);
  if (static_cast<std::size_t>(layout.tile_width) * px > packet_bytes_)
    throw Error("pipeline: a tile row of " + std::to_string(static_cast<std::size_t>(layout.tile_width) * px) +
                " bytes (tile width " + std::to_string(layout.tile_width) + ", " +
                std::string(compositor::format_name(w.format)) + (w.op == Operator::depth ? " + depth" : "") +
                ") does not fit a packet of " + std::to_string(packet_bytes_) +
                " bytes: raise packet_bytes or use narrower tiles");

  lost_ = -1;
  // Per-frame tables.
  stage_of_tile_.assign(static_cast<std::size_t>(layout.tile_count()), -1);
  display_of_tile_.assign(static_cast<std::size_t>(layout.tile_count()), -1);
  stages_.clear();
  dests_.clear();
  heads_.clear();
  empty_.clear();
  expected_ = 0;
  to_produce_ = 0;
  pending_ = 0;
  std::size_t buffer_bytes = 0;
  const std::int32_t tx = layout.tiles_x();
  for (const StageRoute& r : routes.stages) {
    Stage s;
    s.route = r;
    s.tile = layout.tile_rect(r.tile);
    s.rows_per_packet = rows_per_packet(packet_bytes_, s.tile.w, px);
    s.packets = (s.tile.h + s.rows_per_packet - 1) / s.rows_per_packet;
    s.dest_begin = static_cast<std::uint32_t>(dests_.size());
    if (r.downstream >= 0) {
      dests_.push_back(r.downstream);
    } else {
      for (const Display& d : layout.displays) {
        const Layout::TileSpan sp = layout.tiles_of(d.rect);
        const std::int32_t x = r.tile % tx, y = r.tile / tx;
        if (x >= sp.tx0 && x < sp.tx1 && y >= sp.ty0 && y < sp.ty1) dests_.push_back(d.rank);
      }
    }
    s.dest_count = static_cast<std::uint32_t>(dests_.size()) - s.dest_begin;
    s.direct = s.dest_count == 1 && dests_[s.dest_begin] != me;
    s.packet_base = empty_.size();
    empty_.resize(empty_.size() + static_cast<std::size_t>(s.packets), 0);
    buffer_bytes += static_cast<std::size_t>(s.packets) * static_cast<std::size_t>(s.rows_per_packet) *
                    static_cast<std::size_t>(s.tile.w) * px;
    stage_of_tile_[static_cast<std::size_t>(r.tile)] = static_cast<std::int32_t>(stages_.size());
    if (r.upstream < 0) {
      heads_.push_back(static_cast<std::int32_t>(stages_.size()));
      to_produce_ += static_cast<std::size_t>(s.packets);
    } else {
      expected_ += static_cast<std::size_t>(s.packets);
    }
    stages_.push_back(s);
  }
  if (buffer_bytes > buffers_bytes_) {
    buffers_ = std::make_unique_for_overwrite<std::byte[]>(buffer_bytes);
    buffers_bytes_ = buffer_bytes;
  }
  std::size_t offset = 0;
  for (Stage& s : stages_) {
    s.buffer = buffers_.get() + offset;
    offset += static_cast<std::size_t>(s.packets) * static_cast<std::size_t>(s.rows_per_packet) *
              static_cast<std::size_t>(s.tile.w) * px;
  }
  display_received_.assign(routes.display_tiles.size(), 0);
  display_packets_.assign(routes.display_tiles.size(), 0);
  for (std::size_t i = 0; i < routes.display_tiles.size(); ++i) {
    const DisplayTile& d = routes.display_tiles[i];
    display_of_tile_[static_cast<std::size_t>(d.tile)] = static_cast<std::int32_t>(i);
    const Rect t = layout.tile_rect(d.tile);
    const std::int32_t rpp = rows_per_packet(packet_bytes_, t.w, px);
    display_packets_[i] = static_cast<std::uint32_t>((t.h + rpp - 1) / rpp);
    if (d.tail != me) expected_ += display_packets_[i];
  }
  stats.stages = static_cast<std::uint32_t>(stages_.size());
  stats.display_tiles = static_cast<std::uint32_t>(routes.display_tiles.size());

  // The progress loop.
  while (expected_ > 0 || to_produce_ > 0 || pending_ > 0) {
    if (const Status st = hub_->progress(); st != Status::ok)
      fail(w, verbs::describe(hub_->error()), hub_->error().peer);
    bool progressed = pump_receivers(w, stats);
    progressed = pump_sends(w, stats) || progressed;
    if (progressed) continue;
    const Deadline slice = Deadline::after(verbs::kProbeInterval);
    const Status st = hub_->wait(slice.at_ns() < deadline.at_ns() ? slice : deadline);
    if (st == Status::ok) continue;
    if (st != Status::timeout) fail(w, verbs::describe(hub_->error()), hub_->error().peer);
    if (deadline.expired()) fail(w, "deadline passed waiting for " + waiting_for(w), awaited_peer(w));
    // Nothing for a probe interval: probe every peer; a dead one fails its probe.
    for (int p : mesh_->peers()) {
      const Status ps = hub_->probe(links_[static_cast<std::size_t>(p)]->tx);
      if (ps != Status::ok && ps != Status::busy)
        fail(w, "liveness probe failed: " + std::string(status_name(ps)), p);
    }
  }
}

}  // namespace tw::pipeline
