// The C interface (tilewire/tilewire.h) over the frame API: each call
// checks its arguments, runs the C++ inside one try block and turns an
// exception into a status and this thread's message, so nothing throws
// across the boundary.
#include "tilewire/tilewire.h"

#include <chrono>
#include <string>

#include "handles.hpp"
#include "tilewire/core/clock.hpp"

std::string& tw::capi::last_error() {
  thread_local std::string message;
  return message;
}

namespace {

using tw::capi::fail;
using tw::capi::guarded;
using tw::capi::Handles;
using tw::capi::last_error;
using tw::capi::live;
using tw::capi::raw;
using tw::compositor::Operator;
using tw::compositor::PixelFormat;

bool format_of(const tw_format& field, PixelFormat& out) {
  switch (raw(field)) {
    case TW_FORMAT_RGBA8:
      out = PixelFormat::rgba8;
      return true;
    case TW_FORMAT_RGBA16:
      out = PixelFormat::rgba16;
      return true;
    case TW_FORMAT_RGBA32F:
      out = PixelFormat::rgba32f;
      return true;
  }
  return false;
}

tw_format format_to_c(PixelFormat f) {
  switch (f) {
    case PixelFormat::rgba16:
      return TW_FORMAT_RGBA16;
    case PixelFormat::rgba32f:
      return TW_FORMAT_RGBA32F;
    default:
      return TW_FORMAT_RGBA8;
  }
}

bool operator_of(const tw_operator& field, Operator& out) {
  switch (raw(field)) {
    case TW_OP_UNDER:
      out = Operator::under;
      return true;
    case TW_OP_OVER:
      out = Operator::over;
      return true;
    case TW_OP_DEPTH:
      out = Operator::depth;
      return true;
    case TW_OP_MAX:
      out = Operator::max;
      return true;
    case TW_OP_ADD:
      out = Operator::add;
      return true;
  }
  return false;
}

tw::Deadline deadline_of(double seconds) {
  if (!(seconds > 0)) return tw::Deadline::after(std::chrono::nanoseconds(0));
  if (seconds > 1e9) return tw::Deadline::never();
  return tw::Deadline::after(std::chrono::nanoseconds(static_cast<std::int64_t>(seconds * 1e9)));
}

double ms(std::int64_t ns) {
  return static_cast<double>(ns) / 1e6;
}

}  // namespace

extern "C" {

const char* tw_last_error(void) {
  return last_error().c_str();
}

const char* tw_status_name(tw_status status) {
  switch (status) {
    case TW_OK:
      return "ok";
    case TW_ERROR_ARGUMENT:
      return "invalid argument";
    case TW_ERROR_CONFIG:
      return "refused configuration or image";
    case TW_ERROR_TRANSPORT:
      return "transport failure";
    case TW_ERROR_PEER_LOST:
      return "peer lost";
    case TW_ERROR_DEADLINE:
      return "deadline passed";
    case TW_ERROR_NO_MEMORY:
      return "out of memory";
    case TW_ERROR_INTERNAL:
      return "internal error";
  }
  return "unknown status";
}

tw_status tw_context_open(const char* transport, tw_context** out) {
  if (out == nullptr) return fail(TW_ERROR_ARGUMENT, "tw_context_open: out is NULL");
  *out = nullptr;
  auto ctx = std::make_unique<tw_context>();
  const tw_status s = guarded([&] {
    ctx->config = tw::verbs::BootstrapConfig::from_environment();
    ctx->boot = std::make_unique<tw::verbs::Bootstrap>(ctx->config);
    ctx->device =
        tw::verbs::Device::open(transport != nullptr ? transport : "",
                                tw::verbs::DeviceOptions{ctx->config.rank, ctx->config.job_key});
    ctx->description = ctx->device->describe();
  });
  if (s == TW_OK) {
    *out = ctx.release();
    Handles::get().add(*out);
  }
  return s;
}

int tw_context_rank(const tw_context* ctx) {
  return live(ctx) ? ctx->config.rank : -1;
}
int tw_context_size(const tw_context* ctx) {
  return live(ctx) ? ctx->config.size : 0;
}
const char* tw_context_describe(const tw_context* ctx) {
  return live(ctx) ? ctx->description.c_str() : "";
}

tw_status tw_context_barrier(tw_context* ctx) {
  if (!live(ctx))
    return fail(TW_ERROR_ARGUMENT, ctx == nullptr ? "tw_context_barrier: ctx is NULL"
                                                  : "tw_context_barrier: not an open context");
  return guarded([&] { ctx->boot->barrier(); });
}

tw_status tw_context_close(tw_context* ctx) {
  if (ctx == nullptr) return TW_OK;
  if (!Handles::get().remove(ctx))
    return fail(TW_ERROR_ARGUMENT, "tw_context_close: not an open context (closed twice?)");
  ctx->closed = true;
  if (ctx->pipelines == 0) delete ctx;  // else with its last pipeline
  last_error().clear();
  return TW_OK;
}

void tw_pipeline_config_init(tw_pipeline_config* cfg) {
  if (cfg == nullptr) return;
  const tw::pipeline::PipelineConfig d;
  *cfg = tw_pipeline_config{};
  cfg->tile_width = d.tile_width;
  cfg->tile_height = d.tile_height;
  cfg->op = TW_OP_UNDER;
  cfg->format = TW_FORMAT_RGBA8;
  cfg->error_budget_lsb = d.error_budget_lsb;
  cfg->max_images_per_rank = d.max_images_per_rank;
}

namespace {

// The C operator as the pipeline's: the kernel is called through a span
// that mirrors tw_span field for field.
tw_status user_operator_of(const tw_user_operator& c, tw::compositor::UserOperator& op) {
  if (c.name == nullptr)
    return fail(TW_ERROR_ARGUMENT, "tw_pipeline_create: user operator name is NULL");
  op.name = c.name;
  if (c.format_count < 0 || (c.format_count > 0 && c.formats == nullptr))
    return fail(TW_ERROR_ARGUMENT, "tw_pipeline_create: user operator '" + op.name +
                                       "': format_count " + std::to_string(c.format_count) +
                                       " with formats " + (c.formats == nullptr ? "NULL" : "set"));
  for (int32_t i = 0; i < c.format_count; ++i) {
    tw::compositor::PixelFormat f{};
    if (!format_of(c.formats[i], f))
      return fail(TW_ERROR_ARGUMENT, "tw_pipeline_create: user operator '" + op.name +
                                         "': format " + std::to_string(raw(c.formats[i])) +
                                         " is unknown");
    op.formats.push_back(f);
  }
  if (c.order != TW_ORDER_FRONT_TO_BACK && c.order != TW_ORDER_BACK_TO_FRONT)
    return fail(TW_ERROR_ARGUMENT, "tw_pipeline_create: user operator '" + op.name + "': order " +
                                       std::to_string(raw(c.order)) + " is unknown");
  op.commutative = c.commutative != 0;
  op.order = c.order == TW_ORDER_BACK_TO_FRONT ? tw::compositor::UserOrder::back_to_front
                                               : tw::compositor::UserOrder::front_to_back;
  op.uses_depth = c.uses_depth != 0;
  if (c.kernel != nullptr)  // else the pipeline names the missing kernel
    op.kernel = [kernel = c.kernel, data = c.user_data](const tw::compositor::UserSpan& s) {
      const tw_span span{format_to_c(s.format), s.out, s.out_depth, s.dst,
                         s.dst_depth,           s.src, s.src_depth, s.n};
      kernel(&span, data);
    };
  return TW_OK;
}

}  // namespace

tw_status tw_pipeline_create(tw_context* ctx, const tw_pipeline_config* cfg, tw_pipeline** out) {
  if (out == nullptr) return fail(TW_ERROR_ARGUMENT, "tw_pipeline_create: out is NULL");
  *out = nullptr;
  if (ctx == nullptr || cfg == nullptr)
    return fail(TW_ERROR_ARGUMENT, "tw_pipeline_create: ctx or cfg is NULL");
  if (!live(ctx)) return fail(TW_ERROR_ARGUMENT, "tw_pipeline_create: ctx is not an open context");
  tw::pipeline::PipelineConfig pc;
  if (!operator_of(cfg->op, pc.op))
    return fail(TW_ERROR_ARGUMENT,
                "tw_pipeline_create: operator " + std::to_string(raw(cfg->op)) + " is unknown");
  if (!format_of(cfg->format, pc.format))
    return fail(TW_ERROR_ARGUMENT,
                "tw_pipeline_create: format " + std::to_string(raw(cfg->format)) + " is unknown");
  if (cfg->display_count < 0 || (cfg->display_count > 0 && cfg->displays == nullptr))
    return fail(TW_ERROR_ARGUMENT, "tw_pipeline_create: display_count " +
                                       std::to_string(cfg->display_count) + " with displays " +
                                       (cfg->displays == nullptr ? "NULL" : "set"));
  pc.vds_width = cfg->vds_width;
  pc.vds_height = cfg->vds_height;
  pc.tile_width = cfg->tile_width;
  pc.tile_height = cfg->tile_height;
  pc.error_budget_lsb =
      cfg->error_budget_lsb < 0 ? tw::pipeline::PipelineConfig::kSpeedFirst : cfg->error_budget_lsb;
  pc.packet_bytes = cfg->packet_bytes;
  // 0: a config from before the field (or zero-filled): one image a rank.
  pc.max_images_per_rank = cfg->max_images_per_rank == 0 ? 1 : cfg->max_images_per_rank;
  if (cfg->user_operator != nullptr) {
    auto op = std::make_shared<tw::compositor::UserOperator>();
    if (const tw_status s = user_operator_of(*cfg->user_operator, *op); s != TW_OK) return s;
    pc.user_operator = std::move(op);
  }
  auto p = std::make_unique<tw_pipeline>();
  p->ctx = ctx;
  const tw_status s = guarded([&] {
    for (int32_t i = 0; i < cfg->display_count; ++i) {
      const tw_display& d = cfg->displays[i];
      pc.displays.push_back({d.rank, {d.x, d.y, d.w, d.h}});
    }
    if (pc.packet_bytes == 0) pc.packet_bytes = tw::pipeline::packet_bytes_from_env();
    p->pipeline = std::make_unique<tw::pipeline::Pipeline>(*ctx->device, *ctx->boot, pc);
  });
  if (s == TW_OK) {
    *out = p.release();
    ++ctx->pipelines;
    Handles::get().add(*out);
  }
  return s;
}

tw_status tw_pipeline_destroy(tw_pipeline* p) {
  if (p == nullptr) return TW_OK;
  if (!Handles::get().remove(p))
    return fail(TW_ERROR_ARGUMENT, "tw_pipeline_destroy: not a live pipeline (destroyed twice?)");
  tw_context* ctx = p->ctx;
  delete p;  // the pipeline before its context's device and bootstrap
  if (--ctx->pipelines == 0 && ctx->closed) delete ctx;
  last_error().clear();
  return TW_OK;
}

namespace {

tw_status image_of(const char* call, const tw_image& image, tw::pipeline::SourceImage& img) {
  if (!format_of(image.format, img.format))
    return fail(TW_ERROR_ARGUMENT, std::string(call) + ": image format " +
                                       std::to_string(raw(image.format)) + " is unknown");
  if (image.width < 0 || image.height < 0 ||
      (image.color == nullptr && image.width > 0 && image.height > 0))
    return fail(TW_ERROR_ARGUMENT,
                std::string(call) + ": an image of " + std::to_string(image.width) + "x" +
                    std::to_string(image.height) + " needs its colour pixels (color is NULL)");
  img.width = image.width;
  img.height = image.height;
  img.stride = image.stride;
  img.color = image.color;
  img.depth = image.depth;
  img.x = image.x;
  img.y = image.y;
  img.layer = image.layer;
  return TW_OK;
}

}  // namespace

tw_status tw_composite(tw_pipeline* p, const tw_image* image, double timeout_seconds) {
  if (p == nullptr || image == nullptr)
    return fail(TW_ERROR_ARGUMENT, "tw_composite: pipeline or image is NULL");
  if (!live(p)) return fail(TW_ERROR_ARGUMENT, "tw_composite: not a live pipeline (destroyed?)");
  tw::pipeline::SourceImage img;
  if (const tw_status s = image_of("tw_composite", *image, img); s != TW_OK) return s;
  p->framebuffer = nullptr;
  return guarded(
      [&] { p->framebuffer = p->pipeline->composite(img, deadline_of(timeout_seconds)); });
}

tw_status tw_composite_images(tw_pipeline* p, const tw_image* images, int32_t count,
                              double timeout_seconds) {
  if (p == nullptr || count < 0 || (count > 0 && images == nullptr))
    return fail(TW_ERROR_ARGUMENT, "tw_composite_images: pipeline NULL, or " +
                                       std::to_string(count) + " images at " +
                                       (images == nullptr ? "NULL" : "an address"));
  if (!live(p))
    return fail(TW_ERROR_ARGUMENT, "tw_composite_images: not a live pipeline (destroyed?)");
  p->images.resize(static_cast<std::size_t>(count));
  for (int32_t i = 0; i < count; ++i)
    if (const tw_status s =
            image_of("tw_composite_images", images[i], p->images[static_cast<std::size_t>(i)]);
        s != TW_OK)
      return s;
  p->framebuffer = nullptr;
  return guarded(
      [&] { p->framebuffer = p->pipeline->composite(p->images, deadline_of(timeout_seconds)); });
}

tw_status tw_framebuffer_get(const tw_pipeline* p, tw_framebuffer* out) {
  if (p == nullptr || out == nullptr)
    return fail(TW_ERROR_ARGUMENT, "tw_framebuffer_get: pipeline or out is NULL");
  if (!live(p))
    return fail(TW_ERROR_ARGUMENT, "tw_framebuffer_get: not a live pipeline (destroyed?)");
  *out = tw_framebuffer{};
  if (const tw::pipeline::Framebuffer* fb = p->framebuffer) {
    out->format = format_to_c(fb->format);
    out->display = fb->display;
    out->x = fb->rect.x;
    out->y = fb->rect.y;
    out->w = fb->rect.w;
    out->h = fb->rect.h;
    out->stride = fb->stride();
    out->color = fb->color.data();
    out->depth = fb->depth.empty() ? nullptr : fb->depth.data();
  }
  last_error().clear();
  return TW_OK;
}

tw_status tw_frame_stats_get(const tw_pipeline* p, tw_frame_stats* out) {
  if (p == nullptr || out == nullptr)
    return fail(TW_ERROR_ARGUMENT, "tw_frame_stats_get: pipeline or out is NULL");
  if (!live(p))
    return fail(TW_ERROR_ARGUMENT, "tw_frame_stats_get: not a live pipeline (destroyed?)");
  const tw::pipeline::FrameStats& s = p->pipeline->stats();
  *out = tw_frame_stats{};
  out->frame = s.frame;
  out->total_ms = ms(s.total_ns);
  out->exchange_ms = ms(s.exchange_ns);
  out->route_ms = ms(s.route_ns);
  out->composite_ms = ms(s.composite_ns);
  out->display_ms = ms(s.display_ns);
  out->stages = s.stages;
  out->display_tiles = s.display_tiles;
  out->packets_sent = s.packets_sent;
  out->bytes_sent = s.bytes_sent;
  out->bytes_received = s.bytes_received;
  out->pixels_composited = s.pixels_composited;
  out->intermediate = format_to_c(s.intermediate);
  out->error_bound_lsb = s.error_bound_lsb;
  out->connected_peers = s.connected_peers;
  out->queue_pairs = s.queue_pairs;
  out->registered_bytes = s.registered_bytes;
  last_error().clear();
  return TW_OK;
}

}  // extern "C"
