// Host topology through hwloc: the summary line of tw-info and the core
// binding of tw-run and the benchmarks.
#pragma once

#include <string>

namespace tw::support {

struct TopologySummary {
  int packages = 0;
  int cores = 0;
  int pus = 0;
  int numa_nodes = 0;
  std::string line() const;  // "1 package, 2 cores, 2 PUs, 1 NUMA node"
};

TopologySummary topology_summary();

// Binds the calling process to core `index % cores` and returns a
// description ("core 1 (PU 1)"); throws tw::Error on failure.
std::string bind_to_core(int index);
// Where the calling thread may run right now ("PUs 0-1").
std::string current_binding();

}  // namespace tw::support
