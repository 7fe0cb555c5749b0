// DisplaySink: where a display rank's finished frame goes. PNG files now; an
// image relay for remote viewers is one more sink (docs/ARCHITECTURE.md,
// "The nouns"), so a sink must never stall the pipeline for long.
#pragma once

#include <string>

#include "tilewire/pipeline/frame_stats.hpp"
#include "tilewire/pipeline/image.hpp"

namespace tw::pipeline {

class DisplaySink {
 public:
  virtual ~DisplaySink() = default;
  // Called on the display rank after the display barrier, once per frame.
  virtual void present(const Framebuffer& fb, const FrameStats& stats) = 0;
};

// Writes each frame as a PNG: straight (un-premultiplied) RGBA, 8 bits for
// rgba8, 16 bits for rgba16 and rgba32f (clamped to [0, 1]).
// `pattern` is a file name with optional {frame} and {display} fields,
// e.g. "out/frame-{frame}-d{display}.png".
class PngSink : public DisplaySink {
 public:
  explicit PngSink(std::string pattern) : pattern_(std::move(pattern)) {}
  void present(const Framebuffer& fb, const FrameStats& stats) override;
  // The path the last frame went to.
  const std::string& last_path() const noexcept { return last_; }

 private:
  std::string pattern_;
  std::string last_;
};

// Writes `fb` to `path` (throws tw::Error naming the path on failure).
void write_png(const Framebuffer& fb, const std::string& path);

}  // namespace tw::pipeline
