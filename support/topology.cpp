// hwloc topology queries and process binding.
#include "topology.hpp"

#include <hwloc.h>

#include <memory>
#include <string>

#include "tilewire/core/error.hpp"

namespace tw::support {
namespace {

struct TopologyDeleter {
  void operator()(hwloc_topology* t) const noexcept { hwloc_topology_destroy(t); }
};
using Topology = std::unique_ptr<hwloc_topology, TopologyDeleter>;

Topology load() {
  hwloc_topology_t t = nullptr;
  if (hwloc_topology_init(&t) != 0) throw Error("hwloc_topology_init failed");
  Topology owned(t);
  if (hwloc_topology_load(t) != 0) throw Error("hwloc_topology_load failed");
  return owned;
}

std::string plural(int n, const char* word) {
  return std::to_string(n) + " " + word + (n == 1 ? "" : "s");
}

std::string cpuset_text(hwloc_const_cpuset_t set) {
  char* s = nullptr;
  hwloc_bitmap_list_asprintf(&s, set);
  std::string out = s != nullptr ? s : "?";
  free(s);  // NOLINT: hwloc allocates with malloc
  return out;
}

}  // namespace

std::string TopologySummary::line() const {
  return plural(packages, "package") + ", " + plural(cores, "core") + ", " + plural(pus, "PU") +
         ", " + plural(numa_nodes, "NUMA node");
}

TopologySummary topology_summary() {
  Topology t = load();
  TopologySummary s;
  s.packages = hwloc_get_nbobjs_by_type(t.get(), HWLOC_OBJ_PACKAGE);
  s.cores = hwloc_get_nbobjs_by_type(t.get(), HWLOC_OBJ_CORE);
  s.pus = hwloc_get_nbobjs_by_type(t.get(), HWLOC_OBJ_PU);
  s.numa_nodes = hwloc_get_nbobjs_by_type(t.get(), HWLOC_OBJ_NUMANODE);
  return s;
}

std::string bind_to_core(int index) {
  Topology t = load();
  const int cores = hwloc_get_nbobjs_by_type(t.get(), HWLOC_OBJ_CORE);
  if (cores <= 0) throw Error("hwloc: no cores in the topology");
  hwloc_obj_t core =
      hwloc_get_obj_by_type(t.get(), HWLOC_OBJ_CORE, static_cast<unsigned>(index % cores));
  if (hwloc_set_cpubind(t.get(), core->cpuset, HWLOC_CPUBIND_PROCESS) != 0) {
    throw_errno("hwloc_set_cpubind", errno, "(core " + std::to_string(core->logical_index) + ")");
  }
  return "core " + std::to_string(core->logical_index) + " (PU " + cpuset_text(core->cpuset) + ")";
}

std::string current_binding() {
  Topology t = load();
  hwloc_bitmap_t set = hwloc_bitmap_alloc();
  std::string out = "unknown";
  if (hwloc_get_cpubind(t.get(), set, HWLOC_CPUBIND_PROCESS) == 0) out = "PUs " + cpuset_text(set);
  hwloc_bitmap_free(set);
  return out;
}

}  // namespace tw::support
