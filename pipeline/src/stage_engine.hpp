// StageEngine: one progress loop per rank that serves all of its stages and
// display tiles for one frame (docs/ARCHITECTURE.md, "One frame"). Internal to
// the layer.
//
// Every pair of ranks whose routes meet has one Channel each way (made on
// demand, see connections.hpp); it carries the packets of all pipelines
// between the two. A stage never holds a channel slot while it
// waits for credit downstream: it copies the packet into its tile buffer and
// releases the slot, so two ranks that feed each other (different tiles,
// opposite orders) cannot deadlock.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "connections.hpp"
#include "frame_plan.hpp"
#include "tilewire/compositor/pixel.hpp"
#include "tilewire/compositor/user_operator.hpp"
#include "tilewire/pipeline/frame_stats.hpp"
#include "tilewire/pipeline/image.hpp"
#include "tilewire/routing/layout.hpp"
#include "tilewire/routing/packet.hpp"
#include "tilewire/routing/router.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/channel.hpp"
#include "tilewire/verbs/device.hpp"
#include "worker_pool.hpp"

namespace tw::pipeline {

using routing::DisplayTile;
using routing::kPacketEmpty;
using routing::kPacketToDisplay;
using routing::kPacketVersion;
using routing::LocalRoutes;
using routing::PacketHeader;
using routing::StageRoute;

struct FrameWork {
  std::uint32_t frame = 0;
  compositor::Operator op = compositor::Operator::under;
  // Set: every stage composites with it (op is not used); its partial
  // composites travel in `format` (wire == format).
  const compositor::UserOperator* user = nullptr;
  bool depth = false;  // depth planes travel beside the colour (Operator::depth, a user's)
  compositor::PixelFormat format = compositor::PixelFormat::rgba8;  // sources and displays
  // Partial composites between middle stages: `format`, or a wider one. A
  // head sends its own pixels in `format`; a tile's last stage rounds once
  // to `format` and sends that to the display (so a tile of one or two
  // layers never travels wide).
  compositor::PixelFormat wire = compositor::PixelFormat::rgba8;
  // Each stage's own intermediate (by routes->stages; empty: `wire`), from
  // its tile's layer count: never wider than `wire`, which sizes the packet
  // grid of every tile.
  std::span<const compositor::PixelFormat> stage_wire;
  const Layout* layout = nullptr;
  const LocalRoutes* routes = nullptr;
  // This rank's images by index (empty: none) and beside them the rectangle
  // each declared (inside it); a stage's images are routes->stage_images.
  std::span<const SourceImage> images;
  std::span<const Rect> declared;
  Framebuffer* framebuffer = nullptr;  // this rank's display, or null
  std::uint32_t layout_checksum = 0;   // a predicted layout's (0: exchanged)
};

class StageEngine {
 public:
  // Collective (connects nothing: each frame connects the peers its routes
  // need, see Connections). `packet_bytes` is the
  // pixel payload per packet (the caller has checked a tile row fits);
  // slots are sized to hold it.
  StageEngine(verbs::Device& device, verbs::Bootstrap& boot, std::size_t packet_bytes,
              std::uint32_t slots, int threads = 1);
  ~StageEngine();

  int threads() const noexcept { return pool_->size(); }
  // What the channels hold on this rank (see FrameStats).
  int connected_peers() const noexcept { return static_cast<int>(conns_->peers().size()); }
  std::size_t registered_bytes() const noexcept { return conns_->registered_bytes(); }
  std::size_t receive_bytes() const noexcept { return conns_->receive_bytes(); }
  std::uint64_t granted_bytes() const noexcept { return conns_->granted_bytes(); }
  const Connections& connections() const noexcept { return *conns_; }
  // Runs this rank's part of one frame; returns when its stages have sent
  // everything and its display tiles have all arrived. Throws tw::Error
  // naming the peer on a transport error or when the deadline passes.
  void run(const FrameWork& work, FrameStats& stats, Deadline deadline);
  // Declared frames: connects (and closes) what frame `frame`'s routes need
  // and grants its receives before run(), while the renderer renders, so a
  // frame that meets new peers does not wait for their handshakes in
  // composite(), nor its senders for their grants. run() of that frame then
  // connects nothing. `pixel_bytes` is FrameWork::wire's with depth (the
  // packet grid's); `layout_checksum` FrameWork's. Throws as run() does.
  void connect_ahead(const Layout& layout, const LocalRoutes& routes, std::uint32_t frame,
                     std::size_t pixel_bytes, std::uint32_t layout_checksum, Deadline deadline);

  std::size_t packet_bytes() const noexcept { return packet_bytes_; }
  // After run() threw: the rank held responsible (-1: none), for the caller
  // to tell the barrier.
  int lost_rank() const noexcept { return lost_; }

 private:
  struct Stage;
  void frame_peers(const LocalRoutes& routes, int me);
  void prepare_links(std::uint32_t frame, Deadline deadline);
  // The frame's receives granted to the peers that send to this rank (by
  // plan_), its sends waiting for their receivers' grants.
  void grant_receives(const LocalRoutes& routes, std::uint32_t frame,
                      std::uint32_t layout_checksum);
  // Each peer's grant, once it has arrived, against what this rank sends it:
  // a disagreement fails the frame at once, naming the peer.
  // Checks the grants that have arrived; true if it checked any (the
  // progress loop then looks at its counters again before it waits).
  bool check_grants(const FrameWork& w);
  std::uint32_t packets_to(int peer) const noexcept;
  // A peer told this rank of a lost rank (ChannelHub::abort): throws.
  void check_aborted(const FrameWork& w);
  bool pump_receivers(const FrameWork& w, FrameStats& stats);
  bool pump_sends(const FrameWork& w, FrameStats& stats);
  void forward(const FrameWork& w, Stage& s, const PacketHeader& h, const std::byte* pixels,
               compositor::PixelFormat format, FrameStats& stats);
  void on_display_packet(const FrameWork& w, const PacketHeader& h, const std::byte* pixels,
                         compositor::PixelFormat format);
  // Frame, tile and rows of packet `packet` of stage `s` (no flags).
  static PacketHeader header_of(const FrameWork& w, const Stage& s, int packet) noexcept;
  // Where produce() writes a packet's rows: wire layout, or the framebuffer.
  // In rgb8_z24, `color` holds the zr plane and `gb` the gb plane.
  struct Output {
    compositor::PixelFormat format{};
    std::byte* color = nullptr;
    std::size_t color_stride = 0;  // bytes between rows
    float* depth = nullptr;
    std::size_t depth_stride = 0;  // floats between rows
    std::uint16_t* gb = nullptr;
    std::size_t gb_stride = 0;  // values between rows
  };
  void produce(const FrameWork& w, Stage& s, int packet, const std::byte* upstream,
               compositor::PixelFormat upstream_format, const Output& out) const;
  // produce() for a stage of several images: each row composited in the
  // stage's intermediate, image after image, and converted once as it leaves.
  void produce_several(const FrameWork& w, Stage& s, int packet, const std::byte* upstream,
                       compositor::PixelFormat upstream_format, const Output& out) const;
  // The pixels of the stage's images in `band` (0: none there).
  static std::int64_t own_pixels(const FrameWork& w, const Stage& s, const Rect& band) noexcept;
  // produce() for a depth frame packed on the wire (rgb8_z24): packed rows
  // in, packed rows or the framebuffer out.
  void produce_packed(const FrameWork& w, Stage& s, int packet, const std::byte* upstream,
                      const Output& out) const;
  // One row's span where this rank has pixels: `n` of its own (`src`, in
  // the sources' format) over or under upstream's (`up`, null: background)
  // into `out`.
  struct Span {
    std::byte* out = nullptr;
    float* out_depth = nullptr;
    const std::byte* up = nullptr;
    const float* up_depth = nullptr;
    const std::byte* src = nullptr;
    const float* src_depth = nullptr;
    std::size_t n = 0;
    compositor::PixelFormat up_format{}, out_format{};
  };
  // One worker's row scratch, in the wire format: own pixels widened,
  // upstream pixels widened, a row composited wide before it is rounded.
  struct Scratch {
    std::vector<std::byte> widened, upstream_row, wide_row;
    // A user operator's dst at a tile's head: a row of background.
    std::vector<std::byte> background;
    std::vector<float> background_depth;
    // A stage of several images: the row being composited (and, for a user
    // operator, whose kernel may not write in place, its result).
    std::vector<std::byte> row, row_out;
    std::vector<float> row_depth, row_out_depth;
    std::uint64_t depth24_inexact = 0;  // this frame's own pixels not packed exactly
  };
  void composite_span(const FrameWork& w, const Stage& s, const Span& sp, Scratch& scratch) const;
  static void user_span(const FrameWork& w, const Span& sp, const Scratch& scratch) noexcept;
  // The format a stage's packets leave in (see FrameWork::wire).
  static compositor::PixelFormat out_format(const FrameWork& w, const Stage& s) noexcept;
  Output packet_output(const FrameWork& w, const Stage& s, int packet, std::byte* at) const;
  Output framebuffer_output(const FrameWork& w, const Stage& s, int packet) const;
  // What follows a packet's header: nothing (an empty packet), a copy of
  // `src` (a buffered packet), or `src` (upstream rows, null: background)
  // with this rank's pixels composited in, straight into the slot.
  enum class Payload : std::uint8_t { empty, copy, composite };
  // Sends one packet of stage `s` to `dest`; false without credit.
  bool send_packet(const FrameWork& w, Stage& s, int packet, int dest, Payload how,
                   const std::byte* src, compositor::PixelFormat up_format, FrameStats& stats);
  [[noreturn]] void fail(const FrameWork& w, const std::string& what, int peer);
  [[noreturn]] void fail_towards(const FrameWork& w, const std::string& what, int peer);
  [[noreturn]] void fail_for(const FrameWork& w);  // the hub's failed completion
  void tell_peers_lost(int lost) noexcept;
  struct Awaited {
    int peer;
    std::string what;
  };
  Awaited awaited(const FrameWork& w) const;
  void mark_written(std::int32_t tile, int packet) noexcept;
  void clear_unwritten(const FrameWork& w);

  verbs::Bootstrap& boot_;
  std::size_t packet_bytes_;
  int lost_ = -1;
  std::unique_ptr<Connections> conns_;
  std::vector<std::int32_t> peers_;    // this frame's (frame_peers)
  std::vector<PeerPackets> inbound_;   // this frame's senders (grant_receives)
  std::vector<PeerPackets> outbound_;  // and receivers, with what this rank sends each
  std::size_t unchecked_ = 0;          // links whose grant check_grants has not seen yet
  bool connected_ahead_ = false;       // connect_ahead() has prepared frame `ahead_frame_`
  std::uint32_t ahead_frame_ = 0;
  std::int64_t connect_ns_ = 0;  // the last prepare_links(): its time and new pairs
  std::uint32_t peers_connected_ = 0;

  // Per-frame state, capacity reused from frame to frame.
  FramePlan plan_;
  std::vector<Stage> stages_;
  std::vector<std::uint32_t> display_received_;  // by routes->display_tiles index
  std::vector<std::uint8_t> written_;            // per display packet: pixels arrived
  std::vector<std::int32_t> heads_;              // head stages with packets left to produce
  std::vector<std::uint8_t> empty_;              // per stage packet: buffered as empty
  std::unique_ptr<std::byte[]> buffers_;         // tile buffers of the stages
  std::unique_ptr<WorkerPool> pool_;             // the threads packets are composited on
  mutable std::vector<Scratch> scratch_;         // by worker
  std::size_t buffers_bytes_ = 0;
  std::size_t expected_ = 0;    // packets still to receive this frame
  std::size_t to_produce_ = 0;  // head packets still to produce
  std::size_t pending_ = 0;     // buffered packets still waiting for credit
  // Across frames: which framebuffer tiles may hold pixels (0: background
  // for sure), valid while every frame since the last reset ended well.
  std::vector<std::uint8_t> tile_dirty_;
  bool framebuffer_known_ = false;
};

// A stage of this frame: its plan, and how far it has got.
struct StageEngine::Stage : StagePlan {
  compositor::PixelFormat wire = compositor::PixelFormat::rgba8;  // its tile's intermediate
  std::int32_t produced = 0;    // head stages: packets produced so far
  std::int32_t received = 0;    // other stages: packets received so far
  std::byte* buffer = nullptr;  // packets back to back, each in wire layout
};

}  // namespace tw::pipeline
