// An out-of-tree program of the frame-latency model, built against the
// installed package (find_package(tilewire COMPONENTS model)): predicts a
// 4K frame at 64 and 1024 ranks and checks what must hold whatever the
// machine: a positive latency, and more ranks no faster than the fastest
// frame of fewer.
//   ./tw_consumer_model
#include <cstdio>

#include "tilewire/model/frame_model.hpp"

int main() {
  using namespace tw::model;
  try {
    const Machine machine;
    const Scene scene;  // 3840 x 2160, 256-pixel tiles, 60 Hz
    const Prediction small = predict(machine, scene, full_overlap_shape(64, scene));
    const Prediction large = predict(machine, scene, full_overlap_shape(1024, scene));
    if (!(small.latency_max_us > 0) || !(large.latency_max_us >= small.latency_min_us)) {
      std::fprintf(stderr, "tw_consumer_model: implausible latencies %.1f / %.1f us\n",
                   small.latency_max_us, large.latency_max_us);
      return 1;
    }
    std::printf(
        "tw_consumer_model: 4K full overlap, latency %.0f-%.0f us at 64 ranks, "
        "%.0f-%.0f us at 1024\n",
        small.latency_min_us, small.latency_max_us, large.latency_min_us, large.latency_max_us);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "tw_consumer_model: %s\n", e.what());
    return 1;
  }
  return 0;
}
