// tilewire's frame-latency model (tw-model): the paper's four terms
// (synchronization, acquisition, compositing, display) and tilewire's own
// (record exchange and display barrier from the barrier layer's model,
// routing from the router's measured cost, connection set-up and the
// transport footprint), for any N, as pure arithmetic that the tests check
// by hand (docs/PERFORMANCE.md, "The frame model").
//
// Compositing follows the paper's l = (p + N - 1) dt, written as
//   L dt_fill + (p - 1) dt_steady
// with L the longest tile pipeline (stages), p the busiest rank's packets,
// dt_fill one packet through one stage (hop + transfer + composite) and
// dt_steady the interval between packets (the slower of transfer and
// composite, which overlap); a measured dt stands for both, scaled to the
// packet's bytes beyond its fixed part. Ranks that outnumber the cores
// share them: the frame is then no shorter than all the ranks'
// packet-stages and a wake-up for each packet a blocked receiver gets,
// over the cores.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

#include "tilewire/barrier/exchange.hpp"
#include "tilewire/barrier/exchange_model.hpp"
#include "tilewire/compositor/pixel.hpp"
#include "tilewire/routing/layout.hpp"

namespace tw::model {

// A machine's figures: the network, the compositing rate, the router's
// cost, the rates into and out of the pipeline.
struct Machine {
  std::string name = "cluster";
  barrier::ModelParams net;           // hop, post overhead, link GB/s, record bytes, cores, switch
  double compose_mpx = 1000;          // one stage's compositing rate, Mpx/s
  double dt_us = 0;                   // measured packet-stage time (0: from the parts)
  double dt_packet_bytes = 0;         // the packet dt_us was measured at (0: the scene's)
  double dt_fixed_us = 0;             // the part of dt_us a smaller packet still pays
  double route_ns_per_source = 7;     // route_for: a pass over every record
  double route_ns_per_overlap = 0.5;  // and each (tile, source) of the rank's tiles
  double acquire_gbs = 12;            // the image into host memory (PCIe readback)
  double display_gbs = 0;             // into a display rank (0: the link's rate)
  double connect_us = 50;             // one connection's set-up, in the first frame
  double setup_fixed_us = 0;          // the pipeline's set-up beside its connections
  double wake_us = 0;        // a blocked receiver's wake-up a packet, ranks outnumbering cores
  double bootstrap_gbs = 1;  // the bootstrap root's rate for the address all-to-all
  double handoff_us = 1;     // a declared frame's wait for the ahead thread
  int fanout = 4;            // the tree's k
  std::size_t slots = 16;    // slots per channel
};

// What the frame carries and how it is shown.
struct Scene {
  int width = 3840, height = 2160;  // the VDS
  int tile = 256;
  double fps = 60;
  std::size_t packet_bytes = 65536;
  double wire_bpp = 4;     // a pixel between stages (the formats chosen)
  double acquire_bpp = 4;  // the buffers the scene composites: RGBA 4, colour + depth 8, MIP 1
  double display_bpp = 4;  // a pixel into the display
  bool acquire_cut_through = true;  // the image is read back as it is sent (else first)
  bool display_cut_through = true;  // tiles reach the display as they finish
  bool vsync = true;                // the display waits up to half an interval to scan out
  double render_ms = -1;            // the render a declared frame hides (< 0: half an interval)
  // Mixed precision: with `mixed`, a middle stage sends its partial
  // composite in the intermediate the pipeline chooses for its tile's
  // chain (compositor::choose_intermediate of op, format and budget) in
  // place of `format` within wire_bpp; heads send the source, the last
  // stage the display format. The widest choice sizes the packet grid.
  bool mixed = false;
  compositor::Operator op = compositor::Operator::under;
  compositor::PixelFormat format = compositor::PixelFormat::rgba8;
  double budget_lsb = 0.55;  // PipelineConfig's default
};

// What a layout gives the model.
struct LayoutShape {
  int ranks = 0;
  int chain_max = 0;                   // stages in the longest tile pipeline
  double chain_mean = 0;               // over tiles with a source
  std::int64_t packets_max = 0;        // the busiest rank's packets in a frame
  std::int64_t packets_total = 0;      // every rank's
  std::int64_t receives_total = 0;     // packets that arrive from another rank (stages, displays)
  double bytes_max = 0;                // the busiest rank's bytes sent (that rank: packets_max)
  double bytes_total = 0;              // every rank's
  int packet_rows = 0;                 // tile rows a packet carries
  double widest_bpp = 0;               // the widest pixel any stage sends
  std::int64_t image_px_max = 0;       // the largest image (acquired)
  std::int64_t overlaps_max = 0;       // (tile, source) pairs in the busiest router's tiles
  int peers_max = 0;                   // ranks one rank exchanges packets with
  std::int64_t display_bytes_max = 0;  // the busiest display's frame
};
// Every image covers the whole VDS, layers by rank, one display on rank 0.
LayoutShape full_overlap_shape(int n, const Scene& s);
// From a layout's routes (front to back); the scene gives tile, packet and
// pixel sizes (the layout's tile size is replaced by the scene's).
LayoutShape shape_of(routing::Layout layout, const Scene& s);
// Rows of a tile a packet carries: whole tile rows of `bpp` bytes a
// pixel, at least one; packet_grid_rows: of the widest stage_bpp for
// `sources` layers: the pipeline's packet grid).
int rows_per_packet(const Scene& s, double bpp);
int packet_grid_rows(const Scene& s, int sources);
// The bytes a pixel a stage sends: the source's, or in the middle of a
// chain of `layers` (partial) its mixed-precision intermediate's.
double stage_bpp(const Scene& s, int layers, bool partial);

struct Prediction {
  int ranks = 0;
  barrier::ExchangeKind exchange = barrier::ExchangeKind::tree;
  double interval_us = 0;
  // The frame's terms, in us.
  double exchange_us = 0, routing_us = 0, acquisition_us = 0, compositing_us = 0, display_us = 0,
         barrier_us = 0, sync_max_us = 0;
  double dt_fill_us = 0, dt_steady_us = 0;
  bool shared_cores = false;  // compositing bound by the cores the ranks share
  double stage_work_us = 0;   // every rank's packet-stages, us of CPU (no wake-ups)
  double latency_min_us = 0, latency_max_us = 0;
  // The serial part: one call (exchange + routing in composite), declared
  // before the render, and predicted (no exchange, routes in composite).
  double serial_us = 0, serial_declared_us = 0, serial_predicted_us = 0;
  // The transport: every pair connected (today) and only the peers the
  // routes need (connections on demand).
  int qps_mesh = 0, qps_needed = 0;
  double registered_mesh_bytes = 0, registered_needed_bytes = 0;
  double connect_mesh_us = 0, connect_needed_us = 0;  // the first frame's set-up
};
// Throws tw::Error naming the first bad parameter of the machine or scene.
void check(const Machine& m);
void check(const Scene& s);
Prediction predict(const Machine& m, const Scene& s, const LayoutShape& shape);

// A channel slot: the packet and its headers, rounded up to a power of two.
std::size_t slot_bytes(std::size_t packet_bytes) noexcept;

}  // namespace tw::model
