// Pipeline: one frame = bounds, exchange, route, stage engine, display barrier.
#include "tilewire/pipeline/pipeline.hpp"

#include <cstdio>
#include <cstring>
#include <string>
#include <string_view>

#include "ahead_thread.hpp"
#include "packet_check.hpp"
#include "stage_engine.hpp"
#include "tilewire/compositor/kernels.hpp"
#include "tilewire/compositor/precision.hpp"
#include "tilewire/compositor/sparse.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/routing/routing_record.hpp"
#include "worker_pool.hpp"

namespace tw::pipeline {

using compositor::format_name;
using compositor::Operator;

std::size_t packet_bytes_from_env() {
  return static_cast<std::size_t>(core::knob_count_or("TW_PACKET_BYTES", kDefaultPacketBytes));
}

Pipeline::Pipeline(verbs::Device& device, verbs::Bootstrap& boot, PipelineConfig config)
    : device_(device), boot_(boot), config_(std::move(config)) {
  if (config_.packet_bytes == 0) config_.packet_bytes = packet_bytes_from_env();
  (void)compositor::configured_kernel_level();  // a bad TW_KERNEL_LEVEL fails here, not in a kernel
  std::string op_problem;
  if (const compositor::UserOperator* user = config_.user_operator.get()) {
    op_problem = user->check();
    if (op_problem.empty() && !user->accepts(config_.format))
      op_problem = "user operator " + user->describe() + " does not accept the pipeline's " +
                   std::string(format_name(config_.format));
    if (op_problem.empty() && config_.depth_wire != DepthWire::float32)
      op_problem = "depth_wire opaque24 packs the depth operator's frames, not user operator '" +
                   user->name + "'s";
    record_op_ = routing::kUserOperator;
    order_ = user->commutative                                     ? routing::Order::by_rank
             : user->order == compositor::UserOrder::back_to_front ? routing::Order::back_to_front
                                                                   : routing::Order::front_to_back;
    depth_planes_ = user->uses_depth;
  } else {
    record_op_ = config_.op;
    order_ = routing::order_for(config_.op);
    depth_planes_ = config_.op == Operator::depth;
  }
  // What no rank can use, said before the ranks compare their configs.
  if (op_problem.empty() && !(config_.error_budget_lsb >= 0))
    op_problem = "error_budget_lsb " + std::to_string(config_.error_budget_lsb) +
                 " is not a number of LSB at least 0 (kSpeedFirst for none)";
  if (op_problem.empty() &&
      (config_.packet_bytes < kMinPacketBytes || config_.packet_bytes > kMaxPacketBytes))
    op_problem = "packet_bytes " + std::to_string(config_.packet_bytes) + " is outside " +
                 std::to_string(kMinPacketBytes) + ".." + std::to_string(kMaxPacketBytes);
  agree_on_config(op_problem);
  if (config_.displays.empty())
    config_.displays.push_back(Display{0, Rect{0, 0, config_.vds_width, config_.vds_height}});
  layout_.vds_width = config_.vds_width;
  layout_.vds_height = config_.vds_height;
  layout_.tile_width = config_.tile_width;
  layout_.tile_height = config_.tile_height;
  layout_.displays = config_.displays;
  layout_.validate(boot.size());
  if (config_.format == compositor::PixelFormat::rgb8_z24)
    throw Error(
        "pipeline: rgb8+z24 is a wire format, not a source's: use format rgba8 with "
        "depth_wire opaque24");
  if (config_.depth_wire == DepthWire::opaque24 &&
      (config_.op != Operator::depth || config_.format != compositor::PixelFormat::rgba8))
    throw Error(
        "pipeline: depth_wire opaque24 needs the depth operator on rgba8 sources (this "
        "config composites " +
        std::string(compositor::operator_name(config_.op)) + " on " +
        std::string(format_name(config_.format)) + ")");
  const std::size_t px =
      compositor::bytes_per_pixel(config_.format) + (depth_planes_ ? sizeof(float) : 0);
  if (static_cast<std::size_t>(config_.tile_width) * px > config_.packet_bytes)
    throw Error("pipeline: a tile row of " +
                std::to_string(static_cast<std::size_t>(config_.tile_width) * px) +
                " bytes (tile width " + std::to_string(config_.tile_width) + ", " +
                std::string(format_name(config_.format)) + (depth_planes_ ? " + depth" : "") +
                ") is larger than a packet of " + std::to_string(config_.packet_bytes) +
                " bytes: raise packet_bytes (TW_PACKET_BYTES) or use narrower tiles");
  if (config_.max_images_per_rank < 1 || config_.max_images_per_rank > routing::kMaxImagesPerRank)
    throw Error("pipeline: max_images_per_rank " + std::to_string(config_.max_images_per_rank) +
                " is outside 1.." + std::to_string(routing::kMaxImagesPerRank));
  if (config_.max_images_per_rank > 1 && config_.depth_wire == DepthWire::opaque24)
    throw Error("pipeline: depth_wire opaque24 packs one image a rank (max_images_per_rank is " +
                std::to_string(config_.max_images_per_rank) + ")");
  if (config_.max_images_per_rank > 1 && config_.predictor)
    throw Error("pipeline: a layout predictor declares one image a rank (max_images_per_rank is " +
                std::to_string(config_.max_images_per_rank) + ")");
  barrier::MadeExchange made = barrier::make_exchange(
      device, boot,
      sizeof(routing::RoutingRecord) * static_cast<std::size_t>(config_.max_images_per_rank),
      config_.barrier_fanout, config_.exchange);
  barrier_ = std::move(made.exchange);
  exchange_kind_ = made.kind;
  engine_ =
      std::make_unique<StageEngine>(device, boot, config_.packet_bytes, config_.channel_slots,
                                    config_.threads > 0 ? config_.threads : default_threads());
  for (std::size_t i = 0; i < layout_.displays.size(); ++i) {
    if (layout_.displays[i].rank != boot.rank()) continue;
    framebuffer_ = std::make_unique<Framebuffer>();
    framebuffer_->reset(config_.format, layout_.displays[i].rect, static_cast<std::int32_t>(i),
                        depth_planes_);
  }
}

namespace {

// The configuration every rank must share, one "name: value" line each (the
// order fixed), so ranks compare it line by line and name what differs.
std::string shared_config_lines(const PipelineConfig& c) {
  std::string s;
  const auto line = [&](const char* name, const std::string& value) {
    s += name;
    s += ": ";
    s += value;
    s += '\n';
  };
  if (const compositor::UserOperator* user = c.user_operator.get())
    line("operator", "user operator " + user->describe());
  else
    line("operator", "built-in operator " + std::string(compositor::operator_name(c.op)));
  line("format", std::string(compositor::format_name(c.format)));
  line("VDS", std::to_string(c.vds_width) + "x" + std::to_string(c.vds_height));
  line("tiles", std::to_string(c.tile_width) + "x" + std::to_string(c.tile_height));
  std::string displays;
  for (const Display& d : c.displays)
    displays += (displays.empty() ? "" : ", ") + std::string("rank ") + std::to_string(d.rank) +
                " at " + std::to_string(d.rect.x) + "," + std::to_string(d.rect.y) + " " +
                std::to_string(d.rect.w) + "x" + std::to_string(d.rect.h);
  line("displays", displays.empty() ? "rank 0 shows the VDS" : displays);
  char budget[32];
  std::snprintf(budget, sizeof(budget), "%.17g", c.error_budget_lsb);
  line("error budget", budget);
  line("packet bytes", std::to_string(c.packet_bytes));
  line("channel slots", std::to_string(c.channel_slots));
  line("barrier fan-out", std::to_string(c.barrier_fanout));
  line("depth wire", c.depth_wire == DepthWire::opaque24 ? "opaque24" : "float32");
  line("images a rank", std::to_string(c.max_images_per_rank));
  line("predictor", c.predictor ? "set" : "none");
  return s;
}

std::string_view nth_line(std::string_view text, std::size_t n) {
  for (std::size_t i = 0; i < n && !text.empty(); ++i) {
    const auto nl = text.find('\n');
    text = nl == std::string_view::npos ? std::string_view{} : text.substr(nl + 1);
  }
  return text.substr(0, text.find('\n'));
}

}  // namespace

// Before anything is connected, so a disagreement leaves no rank waiting:
// each rank sends its shared configuration (or what is wrong with its
// own), and every rank throws the same error naming the first rank that
// differs, the setting and both values. A configuration that disagrees
// would otherwise fail in the first frame as a rank "lost".
void Pipeline::agree_on_config(const std::string& local_problem) {
  const std::string mine =
      local_problem.empty() ? shared_config_lines(config_) : "!" + local_problem;
  const std::vector<verbs::Blob> all = boot_.allgather(std::as_bytes(std::span(mine)));
  const auto text = [&](std::size_t r) {
    return std::string_view(reinterpret_cast<const char*>(all[r].data()), all[r].size());
  };
  for (std::size_t r = 0; r < all.size(); ++r)
    if (const std::string_view t = text(r); !t.empty() && t[0] == '!')
      throw Error("pipeline: rank " + std::to_string(r) + ": " + std::string(t.substr(1)));
  for (std::size_t r = 1; r < all.size(); ++r) {
    if (all[r] == all[0]) continue;
    for (std::size_t i = 0;; ++i) {
      const std::string_view a = nth_line(text(0), i), b = nth_line(text(r), i);
      if (a == b && !a.empty()) continue;
      const std::string_view name = b.substr(0, b.find(':'));
      const auto value = [](std::string_view l) { return std::string(l.substr(l.find(": ") + 2)); };
      if (name == "operator")
        throw Error("pipeline: rank " + std::to_string(r) + " composites with " + value(b) +
                    ", rank 0 with " + value(a) + ": every rank must register the same operator");
      throw Error("pipeline: rank " + std::to_string(r) + " has " + std::string(name) + " " +
                  value(b) + ", rank 0 " + value(a) +
                  ": every rank must create the pipeline with the same " + std::string(name));
    }
  }
}

Pipeline::~Pipeline() = default;

std::string Pipeline::who() const {
  return "pipeline frame " + std::to_string(frame_) + " on rank " + std::to_string(boot_.rank()) +
         ": ";
}

// A declared (or predicted) rectangle must lie inside the image handed in,
// one image for each declaration.
void Pipeline::covers(std::span<const SourceImage> images,
                      std::span<const Declaration> declared) const {
  if (images.size() != declared.size())
    throw Error(who() + std::to_string(images.size()) + " images for " +
                std::to_string(declared.size()) + " declared");
  for (std::size_t i = 0; i < images.size(); ++i) {
    const SourceImage& image = images[i];
    const Rect& d = declared[i].rect;
    const Rect whole{image.x, image.y, image.width, image.height};
    if (!d.empty() && intersect(d, whole) != d)
      throw Error(who() + "the image " + (images.size() > 1 ? std::to_string(i) + " " : "") +
                  std::to_string(whole.w) + "x" + std::to_string(whole.h) + "+" +
                  std::to_string(whole.x) + "+" + std::to_string(whole.y) +
                  " does not cover the declared " + std::to_string(d.w) + "x" +
                  std::to_string(d.h) + "+" + std::to_string(d.x) + "+" + std::to_string(d.y));
  }
}

void Pipeline::check_images(std::span<const SourceImage> images) const {
  if (images.size() > static_cast<std::size_t>(config_.max_images_per_rank))
    throw Error(who() + std::to_string(images.size()) + " images handed in, more than " +
                "max_images_per_rank " + std::to_string(config_.max_images_per_rank));
  for (std::size_t i = 0; i < images.size(); ++i)
    try {
      check_image(images[i]);
    } catch (const Error& e) {
      if (images.size() == 1) throw;
      throw Error(std::string(e.what()) + " (image " + std::to_string(i) + ")");
    }
}

void Pipeline::check_image(const SourceImage& image) const {
  if (image.format != config_.format)
    throw Error(who() + "the image is " + std::string(format_name(image.format)) +
                " but the pipeline composites " + std::string(format_name(config_.format)));
  if (image.width < 0 || image.height < 0)
    throw Error(who() + "image size " + std::to_string(image.width) + "x" +
                std::to_string(image.height) + " is negative");
  const bool has_pixels = image.width > 0 && image.height > 0;
  if (has_pixels && image.color == nullptr) throw Error(who() + "the image has no colour plane");
  if (has_pixels && depth_planes_ && image.depth == nullptr)
    throw Error(who() +
                (config_.user_operator ? "user operator '" + config_.user_operator->name + "'"
                                       : std::string("the depth operator")) +
                " needs the image's depth plane");
  if (image.stride != 0 && image.stride < static_cast<std::size_t>(image.width) *
                                              compositor::bytes_per_pixel(image.format))
    throw Error(who() + "image stride " + std::to_string(image.stride) + " is shorter than a row");
}

// The image's active bounding box on the VDS (or the whole image).
Rect Pipeline::active_rect(const SourceImage& image) const {
  const bool has_pixels = image.width > 0 && image.height > 0;
  const Rect whole{image.x, image.y, image.width, image.height};
  if (!has_pixels || !config_.trim_to_active) return whole;
  const auto bounds = [&](Operator op) {
    return compositor::active_bounds(op, image.format, image.color, image.depth, image.width,
                                     image.height, image.row_bytes());
  };
  // A user operator's pixel is active when any colour bit is set (the colour
  // operators' rule) or, when it uses depth, its depth is finite.
  compositor::Bounds b = bounds(config_.user_operator ? Operator::add : config_.op);
  if (config_.user_operator && depth_planes_) {
    const compositor::Bounds z = bounds(Operator::depth);
    if (b.empty())
      b = z;
    else if (!z.empty())
      b = {std::min(b.x0, z.x0), std::min(b.y0, z.y0), std::max(b.x1, z.x1), std::max(b.y1, z.y1)};
  }
  return b.empty() ? Rect{image.x, image.y, 0, 0}
                   : Rect{image.x + b.x0, image.y + b.y0, b.width(), b.height()};
}

// Every rank's routing record, in rank order, through the tree barrier.
std::span<const std::byte> Pipeline::exchange(std::span<const Declaration> mine,
                                              Deadline deadline) {
  const auto k = static_cast<std::size_t>(config_.max_images_per_rank);
  my_records_.resize(k);
  for (std::size_t i = 0; i < k; ++i) {
    const Rect r = i < mine.size() && !mine[i].rect.empty() ? mine[i].rect : Rect{0, 0, 0, 0};
    my_records_[i] =
        routing::make_record(boot_.rank(), frame_, r, i < mine.size() ? mine[i].layer : 0,
                             config_.format, record_op_, static_cast<std::int32_t>(i));
  }
  return barrier_->exchange(std::as_bytes(std::span(my_records_)), deadline);
}

// The frame's layout from the records, then this rank's share of the routes.
void Pipeline::solve_routes(std::span<const std::byte> table) {
  layout_.sources.clear();
  const std::size_t k = table.size() / sizeof(routing::RoutingRecord) /
                        static_cast<std::size_t>(boot_.size());  // records a rank
  for (int r = 0; r < boot_.size(); ++r)
    for (std::size_t i = 0; i < k; ++i) {
      routing::RoutingRecord rec;
      std::memcpy(&rec, table.data() + (static_cast<std::size_t>(r) * k + i) * sizeof(rec),
                  sizeof(rec));
      if (const std::string bad = routing::check_record(rec, r, frame_, config_.format, record_op_,
                                                        static_cast<std::int32_t>(i));
          !bad.empty())
        throw Error(who() + bad);
      if (routing::record_has_pixels(rec)) layout_.sources.push_back(routing::source_of(rec));
    }
  routing::route_for(layout_, order_, boot_.rank(), routes_);
}

// The intermediate of a tile of `layers` layers. The same on every rank of
// the tile's chain: the layer count comes from the exchanged records.
compositor::IntermediateChoice Pipeline::intermediate(int layers) const {
  // A user operator's rounding is its kernel's: nothing to widen against.
  if (config_.user_operator) return {config_.format, 0.0, true};
  const std::size_t depth = depth_planes_ ? sizeof(float) : 0;
  const std::size_t row_fits =
      config_.packet_bytes / static_cast<std::size_t>(config_.tile_width) - depth;
  return compositor::choose_intermediate(config_.op, config_.format, std::max(1, layers),
                                         config_.error_budget_lsb, row_fits);
}

compositor::IntermediateChoice Pipeline::widest_intermediate() const {
  // No tile has more layers than there are sources.
  if (config_.depth_wire == DepthWire::opaque24)
    return {compositor::PixelFormat::rgb8_z24, 0.0, true};
  return intermediate(static_cast<int>(layout_.sources.size()));
}

void Pipeline::run_stages(std::span<const SourceImage> images,
                          std::span<const Declaration> declared, FrameStats& st,
                          Deadline deadline) {
  // The widest choice sizes the packet grid; each tile then takes its own.
  const bool packed = config_.depth_wire == DepthWire::opaque24;
  const compositor::IntermediateChoice widest = widest_intermediate();
  st.intermediate = widest.intermediate;
  st.threads = static_cast<std::uint32_t>(engine_->threads());
  st.error_bound_lsb = widest.bound_lsb;
  stage_wire_.clear();
  for (const routing::StageRoute& r : routes_.stages) {
    const compositor::IntermediateChoice c = packed ? widest : intermediate(r.layers);
    stage_wire_.push_back(compositor::bytes_per_pixel(c.intermediate) <=
                                  compositor::bytes_per_pixel(widest.intermediate)
                              ? c.intermediate
                              : widest.intermediate);
    st.error_bound_lsb = std::max(st.error_bound_lsb, c.bound_lsb);
  }
  FrameWork work;
  work.frame = frame_;
  work.op = config_.op;
  work.user = config_.user_operator.get();
  work.depth = depth_planes_;
  work.format = config_.format;
  work.wire = widest.intermediate;
  work.stage_wire = stage_wire_;
  work.layout = &layout_;
  work.routes = &routes_;
  frame_rects_.clear();
  for (const Declaration& d : declared)
    frame_rects_.push_back(d.rect);
  work.images = images;
  work.declared = frame_rects_;
  work.framebuffer = framebuffer_.get();
  work.layout_checksum = layout_checksum_;
  try {
    engine_->run(work, st, deadline);
    // What this frame's routes made the engine hold (connections on demand).
    st.connected_peers = static_cast<std::uint32_t>(engine_->connected_peers());
    st.queue_pairs =
        static_cast<std::uint32_t>(engine_->connected_peers() + barrier_->queue_pairs());
    st.registered_bytes = engine_->registered_bytes() + barrier_->registered_bytes();
    st.receive_bytes = engine_->receive_bytes();
    st.granted_bytes = engine_->granted_bytes();
    st.connections_moved = device_.connections_moved();
  } catch (const Error& e) {
    // Ranks already waiting in the display barrier learn who was lost.
    if (engine_->lost_rank() >= 0) barrier_->report_lost(engine_->lost_rank(), e.what());
    throw;
  }
}

void Pipeline::declare(std::span<const Declaration> declarations, Deadline deadline) {
  if (config_.predictor)
    throw Error(who() + "declare() with a layout predictor: the predictor declares every rank");
  if (declared_)
    throw Error(who() + "declare() called again before composite() took the declared frame");
  if (declarations.size() > static_cast<std::size_t>(config_.max_images_per_rank))
    throw Error(who() + std::to_string(declarations.size()) + " declarations, more than " +
                "max_images_per_rank " + std::to_string(config_.max_images_per_rank));
  for (const Declaration& d : declarations)
    if (d.rect.w < 0 || d.rect.h < 0)
      throw Error(who() + "declared rectangle " + std::to_string(d.rect.w) + "x" +
                  std::to_string(d.rect.h) + " is negative");
  if (!ahead_) ahead_ = std::make_unique<AheadThread>([this] { run_ahead(); });
  declaration_.assign(declarations.begin(), declarations.end());
  for (Declaration& d : declaration_)
    if (d.rect.empty()) d.rect = Rect{0, 0, 0, 0};
  ahead_deadline_ = deadline;
  declared_ = true;
  ahead_->start();
}

// On ahead_: nothing else touches the barrier, the layout or the routes until
// composite() has finished() it.
void Pipeline::run_ahead() {
  const std::int64_t t0 = now_ns();
  const std::span<const std::byte> table = exchange(declaration_, ahead_deadline_);
  const std::int64_t t1 = now_ns();
  solve_routes(table);
  ahead_exchange_ns_ = t1 - t0;
  ahead_route_ns_ = now_ns() - t1;
  // The peers this frame meets first connect now, during the render, not
  // in composite() (connections on demand).
  try {
    const std::size_t px = pixel_bytes(depth_planes_, widest_intermediate().intermediate);
    // Declared frames are exchanged: layout checksum 0.
    engine_->connect_ahead(layout_, routes_, frame_, px, 0, ahead_deadline_);
  } catch (const Error& e) {
    // Ranks already waiting in the display barrier learn who was lost.
    if (engine_->lost_rank() >= 0) barrier_->report_lost(engine_->lost_rank(), e.what());
    throw;
  }
}

namespace {

// Word by word (the records are 32 bytes): a checksum, not a defence.
std::uint32_t layout_checksum(std::span<const std::byte> table) noexcept {
  std::uint64_t h = 0x9E3779B97F4A7C15ULL ^ table.size();
  for (std::size_t at = 0; at + 8 <= table.size(); at += 8) {
    std::uint64_t w;
    std::memcpy(&w, table.data() + at, sizeof(w));
    h = (h ^ w) * 0xFF51AFD7ED558CCDULL;
    h ^= h >> 32;
  }
  const auto c = static_cast<std::uint32_t>(h ^ (h >> 32));
  return c != 0 ? c : 1;  // 0 means "exchanged"
}

}  // namespace

std::span<const std::byte> Pipeline::predict(std::uint32_t& checksum) {
  const auto n = static_cast<std::size_t>(boot_.size());
  predicted_.assign(n, Declaration{});
  config_.predictor(frame_, predicted_);
  predicted_records_.resize(n);
  for (std::size_t r = 0; r < n; ++r) {
    const Declaration& d = predicted_[r];
    if (d.rect.w < 0 || d.rect.h < 0)
      throw Error(who() + "the predictor gave rank " + std::to_string(r) + " a rectangle " +
                  std::to_string(d.rect.w) + "x" + std::to_string(d.rect.h));
    predicted_records_[r] = routing::make_record(static_cast<std::int32_t>(r), frame_,
                                                 d.rect.empty() ? Rect{0, 0, 0, 0} : d.rect,
                                                 d.layer, config_.format, record_op_);
  }
  const std::span<const std::byte> table = std::as_bytes(std::span(predicted_records_));
  checksum = layout_checksum(table);
  return table;
}

const Framebuffer* Pipeline::composite(std::span<const SourceImage> images, Deadline deadline) {
  FrameStats st;
  st.frame = frame_;
  st.format = config_.format;
  st.op = config_.op;
  st.user_operator = config_.user_operator != nullptr;
  const std::int64_t t0 = now_ns();
  std::int64_t t1 = 0, t2 = 0, t3 = 0;
  layout_checksum_ = 0;
  if (config_.predictor) {
    check_images(images);
    t1 = t2 = now_ns();
    solve_routes(predict(layout_checksum_));
    t3 = now_ns();
    st.predicted = true;
    // One image a rank; none is fine where the predictor gave this rank none.
    const Declaration& mine = predicted_[static_cast<std::size_t>(boot_.rank())];
    frame_decl_.assign(images.empty() && mine.rect.empty() ? 0 : 1, mine);
    covers(images, frame_decl_);
  } else if (declared_) {
    declared_ = false;
    ahead_->finish();  // rethrows the exchange's or the routes' error
    t1 = t2 = t3 = now_ns();
    st.declared = true;
    st.declared_wait_ns = t3 - t0;
    check_images(images);
    frame_decl_ = declaration_;
    covers(images, frame_decl_);
  } else {
    check_images(images);
    frame_decl_.clear();
    for (const SourceImage& image : images)
      frame_decl_.push_back({active_rect(image), image.layer});
    t1 = now_ns();
    const std::span<const std::byte> table = exchange(frame_decl_, deadline);
    t2 = now_ns();
    solve_routes(table);
    t3 = now_ns();
  }
  run_stages(images, frame_decl_, st, deadline);
  const std::int64_t t4 = now_ns();
  barrier_->wait(deadline);  // the display barrier ends the frame
  const std::int64_t t5 = now_ns();

  st.bounds_ns = st.declared || st.predicted ? 0 : t1 - t0;
  st.exchange_ns = st.declared ? ahead_exchange_ns_ : t2 - t1;
  st.route_ns = st.declared ? ahead_route_ns_ : t3 - t2;
  st.composite_ns = t4 - t3;
  st.display_ns = t5 - t4;
  st.total_ns = t5 - t0;
  stats_ = st;
  ++frame_;
  if (framebuffer_)
    for (DisplaySink* s : sinks_)
      s->present(*framebuffer_, stats_);
  return framebuffer_.get();
}

}  // namespace tw::pipeline
