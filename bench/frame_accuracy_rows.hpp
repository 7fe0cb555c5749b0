// The rows of tw-accuracy --frame, between the jobs that measure them
// (frame_accuracy.cpp) and the report that prints them
// (frame_accuracy_report.cpp).
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "frame_accuracy.hpp"
#include "scenes.hpp"
#include "tilewire/compositor/kernels.hpp"

namespace tw::bench {

using compositor::Operator;
using compositor::PixelFormat;

struct Job {
  Operator op = Operator::under;
  int ranks = 2;
  support::Scene scene = support::Scene::random;
  double budget = 0.55;
  std::string budget_name;  // "speed", or the budget in LSB
};

// What rank 0 leaves for the parent (plain data in a shared mapping).
struct Outcome {
  bool done = false;
  PixelFormat intermediate = PixelFormat::rgba8;
  double bound_lsb = 0, max_lsb = 0, mean_lsb = 0;
  double max_relative = 0;       // denormal scene: of results at or above FLT_MIN
  std::uint64_t mismatched = 0;  // depth scenes: pixels whose surface differs
  double frame_ms_median = 0, frame_ms_min = 0;
  std::uint64_t wire_bytes = 0;  // all ranks, one frame
  std::uint64_t wire_by_format[3] = {0, 0, 0};
};

struct Row {
  Job job;
  Outcome out;
  double speed_ratio = 0;  // frame time against speed-first (same op, N, scene); 0: none
};

// Prints the table (text or Markdown), JSON and the plot as `o` asks.
void print_frame_accuracy(const FrameAccuracyOptions& o, const std::vector<Row>& rows,
                          std::optional<double> over_vs_under_lsb, double over_vs_under_bound);

}  // namespace tw::bench
