// tw-accuracy --frame: speed against error of whole frames through the
// frame API (Pipeline::composite, real processes over shm), per operator,
// layer count and error budget, on random layers and on the hard cases, as
// a table, Markdown (the README's "Accuracy" section), JSON and a PNG plot.
#pragma once

#include <string>
#include <vector>

namespace tw::bench {

struct FrameAccuracyOptions {
  std::vector<int> ranks{2, 4, 8, 16};  // layer counts of the sweep (one rank per layer; none: 0)
  int hard_ranks = 8;                   // layer count of the hard cases
  std::vector<std::string> scenes;      // the hard cases to run (empty: all)
  int width = 1280, height = 1024;      // the VDS; every source covers it (full overlap)
  int frames = 20, warmup = 3;          // timed frames (median) after the dropped ones, at least
  double min_seconds = 1.0;             // ... and at least this long (short runs are spoiled)
  int rounds = 3;                       // the sweep's jobs interleaved: median of the rounds
  bool json = false, markdown = false;
  std::string plot;  // PNG path, empty: none
};

// Runs every job and prints the table; 0 when every job ran and every
// error is within its bound, 1 otherwise.
int frame_accuracy(const FrameAccuracyOptions& options);

}  // namespace tw::bench
