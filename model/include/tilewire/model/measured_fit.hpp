// A machine file from this host's benchmark reports (bench/model_measure.sh
// collects them in one directory), so no figure of tw-model's measured
// tables is typed in by hand:
//   latency.jsonl  tw-pipeline --mode latency --json   dt per packet-stage
//   barrier.jsonl  tw-barrier --json at N = 2          hop (the model's 2-rank barrier is post +
//   hop) frames.jsonl   tw-pipeline --json                  kernel rate, copy rate, set-up per peer
//   router.json    router_bench --benchmark_format=json  routing cost per source and per overlap
#pragma once

#include <string>

#include "tilewire/model/frame_model.hpp"

namespace tw::model {

struct FitInputs {
  std::string dir;
  std::string transport = "shm";  // shm | rxe | ib: the post overhead and, off shm, the link rate
  int cores = 0;                  // the host's cores (0: one per rank)
};
// Throws tw::Error naming a missing file or a report that lacks a figure.
Machine fit_machine(const FitInputs& in);

// Least squares t = a * sources + b * overlaps over router_bench's
// BM_RouteOneRank rows (us); returns {a, b} in ns.
struct RouteFit {
  double ns_per_source = 0, ns_per_overlap = 0;
  int rows = 0;
};
RouteFit fit_router(const std::string& router_json_path);

}  // namespace tw::model
