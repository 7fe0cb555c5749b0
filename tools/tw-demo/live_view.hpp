// tw-demo's live view (--serve): rank 0's image relay, every display rank's
// relay sink, and the browser's steering. It is the demo's only use of
// tilewire::relay, kept apart so the demo builds without the relay (Boost,
// TurboJPEG): live_view.cpp is the real one, live_view_off.cpp refuses
// --serve and says how to build it.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "tilewire/pipeline/pipeline.hpp"
#include "tilewire/verbs/bootstrap.hpp"

namespace tw::demo {

struct LiveViewOptions {
  std::string serve;                  // ADDRESS:PORT of rank 0's relay
  std::vector<std::string> relay_to;  // further relays every display pushes to
  std::string codec = "jpeg";
  int quality = 80;
  double budget_mbps = 0;  // 0: a fixed quality
};

// Where a viewer last steered the camera (seq 0: nobody has).
struct Steering {
  double azimuth = 0, elevation = 0;
  std::uint64_t seq = 0;
};

class LiveView {
 public:
  // Every rank constructs it (rank 0's relay address is all-gathered);
  // display ranks (shows) add a relay sink to the pipeline.
  LiveView(const LiveViewOptions& options, verbs::Bootstrap& boot, pipeline::Pipeline& pipeline,
           const pipeline::PipelineConfig& config, bool shows);
  ~LiveView();
  LiveView(const LiveView&) = delete;
  LiveView& operator=(const LiveView&) = delete;

  // Rank 0: the newest view a browser asked for; elsewhere seq 0.
  Steering steering() const;
  // Figures the viewer page shows beside the next frame.
  void annotate(double render_ms, double azimuth, double elevation);
  // Publishes the last frame and, on rank 0, prints the relay's counters;
  // false (each said on stderr) when a relay this rank was to feed was
  // never reached.
  bool finish(std::uint64_t steered);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace tw::demo
