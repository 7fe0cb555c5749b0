// The C interface's handles and its error boundary, shared by its
// translation units (tilewire_c.cpp, tilewire_c_mpi.cpp): what a handle
// owns, and guarded(), which turns every exception into a tw_status and
// this thread's message.
#pragma once

#include <cstring>
#include <exception>
#include <memory>
#include <new>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "tilewire/core/error.hpp"
#include "tilewire/pipeline/pipeline.hpp"
#include "tilewire/tilewire.h"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"

struct tw_context {
  tw::verbs::BootstrapConfig config;
  std::unique_ptr<tw::verbs::Bootstrap> boot;
  std::unique_ptr<tw::verbs::Device> device;
  std::string description;
};

struct tw_pipeline {
  tw_context* ctx = nullptr;
  std::unique_ptr<tw::pipeline::Pipeline> pipeline;
  const tw::pipeline::Framebuffer* framebuffer = nullptr;  // of the last frame
  std::vector<tw::pipeline::SourceImage> images;           // tw_composite_images' (reused)
};

namespace tw::capi {

// This thread's message of its last failed call (tw_last_error()).
std::string& last_error();

inline tw_status fail(tw_status s, std::string message) {
  last_error() = std::move(message);
  return s;
}

// tw::Error carries no code; its messages name the failure in fixed words
// (verbs/src/status.cpp, bootstrap.cpp, channel.cpp, stage_engine.cpp).
inline tw_status classify(std::string_view what) {
  const auto has = [&](std::string_view w) { return what.find(w) != std::string_view::npos; };
  if (has("deadline passed") || has("timed out")) return TW_ERROR_DEADLINE;
  if (has("peer lost") || has(" was lost") || has("lost rank") || has("closed the connection"))
    return TW_ERROR_PEER_LOST;
  if (what.starts_with("bootstrap") || what.starts_with("ibverbs") || what.starts_with("shm") ||
      what.starts_with("tilewire::mpi") || has("transport") || has("device"))
    return TW_ERROR_TRANSPORT;
  return TW_ERROR_CONFIG;
}

// Runs `body`, returning TW_OK or the status its exception stands for.
template <class F>
tw_status guarded(F&& body) noexcept {
  try {
    body();
    last_error().clear();
    return TW_OK;
  } catch (const std::bad_alloc&) {
    return fail(TW_ERROR_NO_MEMORY, "out of memory");
  } catch (const tw::Error& e) {
    return fail(classify(e.what()), e.what());
  } catch (const std::exception& e) {
    return fail(TW_ERROR_INTERNAL, std::string("internal error: ") + e.what());
  } catch (...) {
    return fail(TW_ERROR_INTERNAL, "internal error: an unknown exception");
  }
}

// A C caller may store any integer in an enum field, a value C++ may not
// load as the enum: read its bytes as the underlying integer first.
template <class E>
std::underlying_type_t<E> raw(const E& field) {
  std::underlying_type_t<E> v;
  static_assert(sizeof v == sizeof field);
  std::memcpy(&v, &field, sizeof v);
  return v;
}

}  // namespace tw::capi
