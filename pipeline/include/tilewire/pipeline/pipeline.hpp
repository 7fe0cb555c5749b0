// Pipeline: the frame API for renderers that link tilewire, in the spirit of
// IceT's icetCompositeImage. Each rank hands in its image at (x, y, layer);
// display ranks get the composited framebuffer back.
//
//   tw::pipeline::Pipeline p(*device, boot, config);   // collective, once
//   for (;;) {
//     render(image);
//     const Framebuffer* fb = p.composite(image, Deadline::after(5s));  // collective
//     if (fb) show(*fb);
//   }
//
// One frame: the rank's active bounding box becomes its routing record, the
// record exchange (the tree barrier's, or the dissemination all-gather at
// scale: PipelineConfig::exchange) gives every rank every record, every
// rank solves the routes itself, the stage engine connects the pairs the
// routes need (once) and runs this rank's stages and display tiles, and a
// display barrier ends the frame (docs/ARCHITECTURE.md, "One frame",
// "Connections on demand").
//
// Declared before rendering, the exchange and the route solve run while the
// renderer renders, and composite() only composites:
//
//   p.declare({rect, layer}, deadline);   // collective, before rendering
//   render(image);                        // the exchange runs meanwhile
//   p.composite(image, deadline);
//
// A rank that holds several blocks hands in a list of images, each with its
// own place and layer (up to PipelineConfig::max_images_per_rank):
//
//   const SourceImage blocks[] = {a, b, c};
//   p.composite(blocks, deadline);
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "tilewire/barrier/exchange.hpp"
#include "tilewire/barrier/tree_barrier.hpp"
#include "tilewire/compositor/pixel.hpp"
#include "tilewire/compositor/precision.hpp"
#include "tilewire/compositor/user_operator.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/pipeline/display_sink.hpp"
#include "tilewire/pipeline/frame_stats.hpp"
#include "tilewire/pipeline/image.hpp"
#include "tilewire/routing/layout.hpp"
#include "tilewire/routing/router.hpp"
#include "tilewire/routing/routing_record.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::pipeline {

// Pixel payload per packet: 64 KiB (64 rows of a 256-pixel RGBA8 tile): a
// packet's fixed cost shrinks with its size faster than the pipeline fill
// (N - 1) dt grows (docs/PERFORMANCE.md, "Packet size"). TW_PACKET_BYTES.
inline constexpr std::size_t kDefaultPacketBytes = core::knob_default("TW_PACKET_BYTES");
// What a packet may be (as TW_PACKET_BYTES): a slot holds one.
inline constexpr std::size_t kMinPacketBytes = 64;
inline constexpr std::size_t kMaxPacketBytes = std::size_t{64} << 20;

// What a depth frame's packets carry between ranks.
enum class DepthWire : std::uint8_t {
  // The sources' colour and float depth as they are (8 bytes a pixel in RGBA8).
  float32,
  // Opaque RGB8 and a 24-bit depth code (6 bytes a pixel; compositor/depth24.hpp)
  // for an opaque scene with depth in [0, 1], as a GPU depth buffer reads
  // back: the same frame as float32 when every pixel is an opaque surface
  // at a 24-bit depth or background; FrameStats::depth24_inexact counts
  // this rank's pixels that were not. Needs op depth and format rgba8.
  opaque24,
};

// What a rank will hand in, said before it renders: where its pixels will be
// on the VDS (empty: none this frame) and its layer. A renderer knows this
// from its data and the view (a brick's screen-space bounds).
struct Declaration {
  Rect rect;
  std::int32_t layer = 0;
};

// Every rank's declaration for frame `frame` (out[r] for rank r, out.size()
// ranks), computed on each rank alike from what they all know (a volume's
// bricks under the frame's camera): the frame then needs no exchange. A rank
// whose prediction differs is named when its packets arrive (a layout
// checksum travels in every packet header), not left to show a wrong image.
using LayoutPredictor = std::function<void(std::uint32_t frame, std::span<Declaration> out)>;

struct PipelineConfig {
  compositor::Operator op = compositor::Operator::under;
  // Set: the frame composites with this operator instead of `op` (which is
  // then not used). Every rank must register the same one (name, formats,
  // properties); the constructor names a rank that differs. `format` must be
  // one it accepts; partial composites travel in `format` (the error budget
  // and depth_wire do not apply: the kernel's rounding is its own).
  std::shared_ptr<const compositor::UserOperator> user_operator;
  compositor::PixelFormat format = compositor::PixelFormat::rgba8;
  std::int32_t vds_width = 0, vds_height = 0;
  std::int32_t tile_width = 256, tile_height = 256;
  std::vector<Display> displays;  // empty: rank 0 shows the whole VDS
  std::size_t packet_bytes = 0;   // 0: TW_PACKET_BYTES, else kDefaultPacketBytes
  // Slots per (upstream, downstream) pair, a power of two: 16 blend as fast
  // as 32 with half the ring memory (docs/PERFORMANCE.md, "Slots").
  std::uint32_t channel_slots = 16;
  int barrier_fanout = barrier::kDefaultFanout;
  // The record exchange: automatic picks by N from the exchange model (the
  // tree on one oversubscribed host, dissemination at scale), TW_EXCHANGE
  // forces one; rank 0's choice is the job's.
  barrier::ExchangeKind exchange = barrier::ExchangeKind::automatic;
  // Declare only the active bounding box of each image (sources drop out of
  // tiles they have no pixels in). Off: declare the whole image.
  bool trim_to_active = true;
  // Error budget of a frame against float64, in 8-bit LSB. Each frame the
  // partial composites travel in the cheapest format whose bound for the
  // frame's layer count meets it, rounded once at the display: 0.55 is
  // correctly rounded up to a hair. kSpeedFirst keeps `format` throughout.
  double error_budget_lsb = 0.55;
  static constexpr double kSpeedFirst = 1e300;
  DepthWire depth_wire = DepthWire::float32;  // depth frames only
  // Set: each frame's layout comes from it, not from an exchange; the
  // image must cover this rank's predicted rectangle.
  LayoutPredictor predictor;
  // The most images a rank hands in to one frame (several blocks of a
  // volume, each with its own bounds and layer), 1..routing::kMaxImagesPerRank:
  // each rank sends this many routing records a frame (32 bytes each).
  int max_images_per_rank = 1;
  // Threads this rank composites on (the progress loop is one of them; a
  // large packet's rows are shared out). 0: TW_THREADS, else the CPUs of
  // the rank's affinity mask shared among the host's ranks, 1 when the
  // launcher does not say how many share it or they outnumber the CPUs.
  int threads = 0;
};

class StageEngine;
class AheadThread;

class Pipeline {
 public:
  // Collective over all ranks of `boot`; every rank passes the same config.
  // Sets up the record exchange and the barrier; pairs of ranks connect
  // later, in the first frame whose routes join them.
  // Throws tw::Error on every rank when one rank's operator differs (named).
  Pipeline(verbs::Device& device, verbs::Bootstrap& boot, PipelineConfig config);
  // Closes this rank's channels: destroy it once every rank's last composite
  // has returned (a Bootstrap barrier), or a peer still in that frame's
  // display barrier sees this rank as lost.
  ~Pipeline();
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  // Collective: composites one frame. Returns this rank's display framebuffer
  // (valid until the next call) or nullptr when the rank shows no display.
  // Throws tw::Error naming the rank at fault: a mismatched format or
  // operator, an image of the wrong format, a lost rank, a missed deadline.
  const Framebuffer* composite(const SourceImage& image, Deadline deadline) {
    return composite(std::span(&image, 1), deadline);
  }
  // Several images of this rank (0 .. max_images_per_rank of them), each
  // placed and layered on its own; list index i is the image's index in the
  // layout (equal layers are ordered by rank, then index).
  const Framebuffer* composite(std::span<const SourceImage> images, Deadline deadline);

  // Collective, before rendering a frame: exchanges the declaration and
  // solves the routes on a thread of the pipeline's own (asleep otherwise)
  // and returns at once; the next composite() waits for that (reported as
  // FrameStats::declared_wait_ns) and composites `image`, which must cover
  // the declared rectangle (pixels outside it are not shown; no bounding
  // box is taken). Throws tw::Error when a declaration is already pending;
  // the exchange's own errors surface from composite().
  void declare(const Declaration& declaration, Deadline deadline) {
    declare(std::span(&declaration, 1), deadline);
  }
  // Several images' declarations; composite() then takes as many images.
  void declare(std::span<const Declaration> declarations, Deadline deadline);

  // Display sinks on this rank, called after each frame (not owned).
  void add_sink(DisplaySink& sink) { sinks_.push_back(&sink); }

  const FrameStats& stats() const noexcept { return stats_; }
  const PipelineConfig& config() const noexcept { return config_; }
  // The layout of the last frame (sources from the exchanged records); not
  // while a declared frame is pending (declare() rewrites it on its thread).
  const Layout& layout() const noexcept { return layout_; }
  std::size_t packet_bytes() const noexcept { return config_.packet_bytes; }
  // The record exchange the job runs (tree or dissemination).
  barrier::ExchangeKind exchange_kind() const noexcept { return exchange_kind_; }

 private:
  verbs::Device& device_;
  verbs::Bootstrap& boot_;
  PipelineConfig config_;
  Layout layout_;
  // The steps of composite(), in order.
  void check_image(const SourceImage& image) const;
  void check_images(std::span<const SourceImage> images) const;
  void covers(std::span<const SourceImage> images, std::span<const Declaration> declared) const;
  Rect active_rect(const SourceImage& image) const;  // after check_images()
  // Every rank's records (max_images_per_rank a rank; unused ones empty).
  std::span<const std::byte> exchange(std::span<const Declaration> mine, Deadline deadline);
  void solve_routes(std::span<const std::byte> table);
  // declare()'s work, on ahead_: exchange and routes of declaration_.
  void run_ahead();
  // The frame's records from config_.predictor; returns their checksum.
  std::span<const std::byte> predict(std::uint32_t& checksum);
  void run_stages(std::span<const SourceImage> images, std::span<const Declaration> declared,
                  FrameStats& st, Deadline deadline);
  std::string who() const;
  // Construction: every rank's operator against rank 0's (a collective).
  // Every rank's configuration against rank 0's (each throws the same
  // error naming the first rank that differs and both values).
  void agree_on_config(const std::string& local_problem);
  // The intermediate for a tile of `layers` layers (all sources with
  // pixels: the frame's widest, which sizes every tile's packet grid).
  compositor::IntermediateChoice intermediate(int layers) const;
  // The widest intermediate this frame's layout can need: it sizes every
  // tile's packet grid.
  compositor::IntermediateChoice widest_intermediate() const;

  // What the operator implies, fixed at construction.
  compositor::Operator record_op_ = compositor::Operator::under;  // or routing::kUserOperator
  routing::Order order_ = routing::Order::front_to_back;
  bool depth_planes_ = false;  // depth travels beside the colour
  routing::LocalRoutes routes_;
  std::vector<compositor::PixelFormat> stage_wire_;  // by routes_.stages
  std::unique_ptr<barrier::RecordExchange> barrier_;
  barrier::ExchangeKind exchange_kind_ = barrier::ExchangeKind::tree;
  std::unique_ptr<StageEngine> engine_;
  std::unique_ptr<Framebuffer> framebuffer_;
  std::vector<DisplaySink*> sinks_;
  FrameStats stats_;
  std::uint32_t frame_ = 0;
  // This frame's declarations (one an image) and the records they make.
  std::vector<Declaration> frame_decl_;
  std::vector<Rect> frame_rects_;
  std::vector<routing::RoutingRecord> my_records_;
  // declare(): the pending declarations, and what their exchange and routes took.
  bool declared_ = false;
  std::vector<Declaration> declaration_;
  Deadline ahead_deadline_ = Deadline::never();
  std::int64_t ahead_exchange_ns_ = 0, ahead_route_ns_ = 0;
  std::unique_ptr<AheadThread> ahead_;  // started by the first declare()
  // A predicted frame: every rank's declaration and record.
  std::vector<Declaration> predicted_;
  std::vector<routing::RoutingRecord> predicted_records_;
  std::uint32_t layout_checksum_ = 0;  // this frame's (0: exchanged)
};

// Reads TW_PACKET_BYTES (bytes), else kDefaultPacketBytes.
std::size_t packet_bytes_from_env();

}  // namespace tw::pipeline
