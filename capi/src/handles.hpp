// The C interface's handles and its error boundary, shared by its
// translation units (tilewire_c.cpp, tilewire_c_mpi.cpp): what a handle
// owns, and guarded(), which turns every exception into a tw_status and
// this thread's message.
#pragma once

#include <cstring>
#include <exception>
#include <memory>
#include <mutex>
#include <new>
#include <string>
#include <string_view>
#include <type_traits>
#include <unordered_set>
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
  // Its pipelines keep it alive: a context closed before them is freed
  // with the last one (tw_context_close, tw_pipeline_destroy).
  int pipelines = 0;
  bool closed = false;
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

// The handles this process has handed out and not yet closed or destroyed:
// a call with any other pointer (closed twice, used after destroy, never
// ours) is refused with TW_ERROR_ARGUMENT instead of followed. A freed
// handle whose address a new handle reuses cannot be told apart
// (tilewire.h says so).
class Handles {
 public:
  static Handles& get() {
    static Handles h;
    return h;
  }
  void add(const void* h) {
    const std::lock_guard lock(m_);
    live_.insert(h);
  }
  bool remove(const void* h) {
    const std::lock_guard lock(m_);
    return live_.erase(h) == 1;
  }
  bool live(const void* h) const {
    const std::lock_guard lock(m_);
    return live_.contains(h);
  }

 private:
  mutable std::mutex m_;
  std::unordered_set<const void*> live_;
};
inline bool live(const void* h) {
  return h != nullptr && Handles::get().live(h);
}

inline tw_status fail(tw_status s, std::string message) {
  last_error() = std::move(message);
  return s;
}

// tw::Error carries no code; its messages name the failure in fixed words
// (verbs/transport/src/status.cpp, bootstrap.cpp, channel.cpp, stage_engine.cpp).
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
