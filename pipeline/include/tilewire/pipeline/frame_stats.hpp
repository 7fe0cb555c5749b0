// FrameStats: what one frame cost on this rank, the struct display sinks and
// benchmarks read (times in nanoseconds, CLOCK_MONOTONIC_RAW).
#pragma once

#include <cstdint>

#include "tilewire/compositor/pixel.hpp"

namespace tw::pipeline {

struct FrameStats {
  std::uint32_t frame = 0;
  compositor::PixelFormat format = compositor::PixelFormat::rgba8;
  compositor::Operator op = compositor::Operator::under;
  bool user_operator = false;     // composited with PipelineConfig::user_operator (op not used)
  std::int64_t bounds_ns = 0;     // active bounding box of the own image
  std::int64_t exchange_ns = 0;   // routing-record exchange (the tree barrier)
  std::int64_t route_ns = 0;      // local route solve
  std::int64_t composite_ns = 0;  // stage engine: own stages and display tiles done
  std::int64_t display_ns = 0;    // display barrier (waiting for the slowest rank)
  std::int64_t total_ns = 0;
  // A declared frame (Pipeline::declare): exchange_ns and route_ns ran
  // while the renderer rendered; this is what composite() still waited for
  // them, the frame's serial part.
  bool declared = false;
  bool predicted = false;  // the layout came from the predictor: no exchange
  std::int64_t declared_wait_ns = 0;
  std::uint32_t threads = 1;        // threads this rank composited on
  std::uint32_t stages = 0;         // stages this rank ran
  std::uint32_t display_tiles = 0;  // tiles this rank's display received
  std::uint64_t packets_sent = 0;
  std::uint64_t empty_packets_sent = 0;  // headers only: nothing to composite there
  std::uint64_t bytes_sent = 0;          // payload bytes, headers included
  std::uint64_t bytes_received = 0;      // payload bytes, headers included
  std::uint64_t pixels_composited = 0;   // own pixels merged into packets (copies included)
  std::uint64_t deferred_packets = 0;    // waited for credit in a tile buffer
  // The stage engine's waits that ended with nothing arrived (a liveness
  // slice, 100 ms, passed): a peer far behind, or a wakeup missed. 0 when
  // every rank is in the frame.
  std::uint32_t idle_waits = 0;
  // What this rank holds for the transport: peers its stage engine has
  // channels to, queue pairs (endpoints) of the engine and the barrier, the
  // bytes they register (pinned on ibverbs), the receive side's share (the
  // receive pool and each link's control words) and of the pool what this
  // frame granted the ranks that sent to this one.
  std::uint32_t connected_peers = 0;
  std::uint32_t queue_pairs = 0;
  std::uint64_t registered_bytes = 0;
  std::uint64_t receive_bytes = 0;
  std::uint64_t granted_bytes = 0;
  // Pairs this frame connected (a route met the peer first) and the time
  // spent connecting them and closing idle ones: inside composite_ns, or,
  // declared, during the render (inside declared_wait_ns if it was longer).
  std::uint32_t peers_connected = 0;
  std::int64_t connect_ns = 0;
  bool connected_ahead = false;  // declared: the pairs were prepared off composite()'s path
  // Two rails (ibverbs:A+B): this rank's connections that have moved off a
  // failed rail so far (Device::connections_moved; 0 on one rail).
  std::uint64_t connections_moved = 0;
  // Mixed precision: the format partial composites travelled in, the bound
  // of the frame's result against float64 (8-bit LSB; a user operator's: 0,
  // the pipeline adds no rounding to its kernel's), and pixel bytes sent
  // by format (index: PixelFormat).
  compositor::PixelFormat intermediate = compositor::PixelFormat::rgba8;
  double error_bound_lsb = 0;
  std::uint64_t bytes_sent_by_format[4] = {0, 0, 0, 0};
  // DepthWire::opaque24: this rank's pixels the 24-bit packing did not carry
  // exactly (not opaque, depth outside [0, 1] or between two codes, colour
  // on background).
  std::uint64_t depth24_inexact = 0;
};

}  // namespace tw::pipeline
