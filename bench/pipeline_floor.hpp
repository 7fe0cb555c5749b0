// The floor beside tw-pipeline's figures: what the busiest rank must move,
// at this host's own copy and kernel rates (measured here, out of cache, as
// shm_floor and compositor_bench measure them), and what all ranks must do
// on the cores they share.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tilewire/compositor/pixel.hpp"

namespace tw::bench {

struct HostRates {
  double copy_gbs = 0;    // memcpy of 64 KiB blocks, out of cache
  double kernel_mpx = 0;  // the frame's operator out of place, out of cache
  std::string kernel;     // what was timed
};
// About half a second: run it while no other rank computes. `packed_depth`:
// the depth test on rows packed as rgb8+z24 (DepthWire::opaque24).
HostRates measure_rates(compositor::Operator op, compositor::PixelFormat format,
                        bool packed_depth = false);

// One rank's share of a frame, from its FrameStats.
struct RankWork {
  std::uint64_t bytes_received = 0, bytes_sent = 0, pixels_composited = 0;
  std::uint64_t depth24_inexact = 0;
  std::uint64_t connected_peers = 0, queue_pairs = 0, registered_bytes = 0, receive_bytes = 0;
  std::uint64_t granted_bytes = 0;
};

struct Floor {
  int busiest_rank = 0;
  double busiest_ms =
      0;  // the busiest rank alone: receive + send at the copy rate, its pixels at the kernel rate
  double shared_ms = 0;  // every rank's work on `cores` cores
  double floor_ms() const { return busiest_ms > shared_ms ? busiest_ms : shared_ms; }
};
Floor floor_of(const std::vector<RankWork>& ranks, const HostRates& rates, int cores);

}  // namespace tw::bench
