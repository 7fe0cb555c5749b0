// RelaySink: the display sink that puts a display rank's frames on the relay.
// present() only copies the framebuffer into a slot (the newest frame wins;
// the pipeline never waits for a viewer, the network or the encoder); a
// thread of the sink's encodes the frame and hands it to a Server in this
// process and/or to relays elsewhere (Feed: the /feed WebSocket).
#pragma once

#include <condition_variable>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "tilewire/pipeline/display_sink.hpp"
#include "tilewire/relay/codec.hpp"
#include "tilewire/relay/server.hpp"

namespace tw::relay {

// Pushes frames to a relay's /feed (ws://host:port/feed?token=T) from a
// thread of its own, newest frame first; reconnects after a failure (at most
// once a second), so a relay that is down or slow only loses frames.
class Feed {
 public:
  explicit Feed(std::string url);  // throws tw::Error naming a malformed URL
  ~Feed();
  Feed(const Feed&) = delete;
  Feed& operator=(const Feed&) = delete;
  void offer(std::shared_ptr<const RelayFrame> f);  // never blocks
  std::uint64_t sent() const noexcept;
  std::uint64_t dropped() const noexcept;
  std::string last_error() const;
  const std::string& url() const noexcept;

  struct Impl;

 private:
  std::unique_ptr<Impl> impl_;
};

struct RelaySinkOptions {
  EncodeOptions encode;
  // JPEG only, 0: off. The byte rate the frames may take: the quality
  // follows it from frame to frame (down to 10, up to encode.quality) at the
  // frame rate the sink sees.
  double budget_bytes_per_second = 0;
  int vds_width = 0, vds_height = 0;  // the page draws every display in place
  std::vector<pipeline::Rect> displays;
};

class RelaySink : public pipeline::DisplaySink {
 public:
  // `local` (may be null) outlives the sink; `feeds` are relay URLs.
  RelaySink(RelaySinkOptions options, Server* local, const std::vector<std::string>& feeds = {});
  ~RelaySink() override;  // encodes and hands on the last frame presented, then stops
  RelaySink(const RelaySink&) = delete;
  RelaySink& operator=(const RelaySink&) = delete;

  void present(const pipeline::Framebuffer& fb, const pipeline::FrameStats& stats) override;
  // A figure the pipeline does not know (the renderer's time, the view), shown
  // with the next frame presented: milliseconds, or any number.
  void annotate(const std::string& key, double value);

  std::uint64_t presented() const;
  std::uint64_t encoded() const;
  std::uint64_t dropped() const;  // presented while the encoder was busy, never encoded
  // Waits until `n` frames were encoded (false: the deadline passed first).
  bool wait_encoded(std::uint64_t n, Deadline d) const;
  int quality() const;  // the JPEG quality of the last frame
  // Each feed that has never delivered a frame and has an error: "URL: why"
  // (a relay that was never reached, so its viewers saw nothing).
  std::vector<std::string> unreached_feeds() const;

 private:
  struct Pending {
    pipeline::Framebuffer fb;
    pipeline::FrameStats stats;
    std::map<std::string, double> notes;
    std::int64_t presented_ms = 0;  // wall clock, for the latency to the browser's paint
  };
  void run();  // the encoder thread
  RelaySinkOptions options_;
  Server* local_;
  std::vector<std::unique_ptr<Feed>> feeds_;
  mutable std::mutex mu_;
  std::condition_variable wake_;
  mutable std::condition_variable encoded_cv_;
  int quality_ = 0;
  double fps_ = 0;  // frames per second the sink sees (smoothed)
  std::int64_t last_presented_ms_ = 0;
  Pending pending_, encoding_;
  std::map<std::string, double> notes_;
  bool have_ = false, stop_ = false;
  std::uint64_t presented_ = 0, encoded_ = 0, dropped_ = 0;
  std::thread thread_;
};

}  // namespace tw::relay
