// tw-info: what tilewire can use on this host (like ibv_devinfo + ucx_info -d):
// transports, RDMA devices and their RoCE v2 GIDs, the compositor's SIMD
// level and the hwloc topology.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <exception>

#include "../common/json.hpp"
#include "../common/topology.hpp"
#include "tilewire/compositor/simd.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/probe.hpp"

namespace {

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v)
    s += (s.empty() ? "" : ", ") + x;
  return s;
}

std::string auto_choice() {
  try {
    return tw::verbs::Device::open("auto")->describe();
  } catch (const std::exception& e) {
    return std::string("none (") + e.what() + ")";
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"tw-info: transports, RDMA devices, SIMD level and topology tilewire sees here"};
  bool json = false;
  app.add_flag("--json", json, "machine-readable output");
  CLI11_PARSE(app, argc, argv);

  const auto transports = tw::verbs::transports_built();
  const auto probe = tw::verbs::probe_ibverbs();
  const std::string simd = tw::compositor::simd_level();
  const std::string cpu = tw::compositor::cpu_simd_level();
  const auto compiled = tw::compositor::simd_targets_compiled();
  const auto topo = tw::tools::topology_summary();
  const std::string chosen = auto_choice();

  if (json) {
    tw::tools::JsonWriter w;
    w.begin_object();
    w.field("version", TW_VERSION);
    w.begin_array("transports");
    for (const auto& t : transports)
      w.value(t);
    w.end_array();
    w.begin_object("ibverbs");
    w.field("available", probe.available);
    if (!probe.available) {
      w.field("reason", probe.reason);
      w.field("errno", probe.error);
    }
    w.begin_array("devices");
    for (const auto& d : probe.devices) {
      w.begin_object()
          .field("name", d.name)
          .field("node_guid", d.node_guid)
          .field("max_qp", d.max_qp);
      w.begin_array("ports");
      for (const auto& p : d.ports) {
        w.begin_object()
            .field("port", p.port)
            .field("state", p.state)
            .field("active_mtu", p.active_mtu);
        w.field("link_layer", p.link_layer).field("lid", p.lid);
        w.begin_array("gids");
        for (const auto& g : p.gids)
          w.begin_object()
              .field("index", g.index)
              .field("gid", g.gid)
              .field("type", g.type)
              .end_object();
        w.end_array().end_object();
      }
      w.end_array().end_object();
    }
    w.end_array().end_object();
    w.field("auto", chosen);
    w.begin_object("simd").field("dispatch", simd).field("cpu", cpu);
    w.begin_array("compiled");
    for (const auto& t : compiled)
      w.value(t);
    w.end_array().end_object();
    w.begin_object("topology").field("packages", topo.packages).field("cores", topo.cores);
    w.field("pus", topo.pus).field("numa_nodes", topo.numa_nodes).end_object();
    w.end_object();
    fmt::print("{}\n", w.str());
    return 0;
  }

  fmt::print("tilewire {}\n", TW_VERSION);
  fmt::print("transports: {}\n", join(transports));
  fmt::print("ibverbs:\n");
  if (!probe.available) fmt::print("  no usable RDMA device: {}\n", probe.reason);
  for (const auto& d : probe.devices) {
    fmt::print("  {} (node GUID {}, max QPs {})\n", d.name, d.node_guid, d.max_qp);
    for (const auto& p : d.ports) {
      fmt::print("    port {}: {}, active MTU {}, link layer {}", p.port, p.state, p.active_mtu,
                 p.link_layer);
      if (p.link_layer == "InfiniBand") fmt::print(", LID {}", p.lid);
      fmt::print("\n");
      if (p.gids.empty()) fmt::print("      no RoCE v2 GID (the netdev needs an IP address)\n");
      for (const auto& g : p.gids)
        fmt::print("      GID[{}] {} ({})\n", g.index, g.gid, g.type);
    }
  }
  fmt::print("auto transport: {}\n", chosen);
  fmt::print("compositor SIMD: {} (CPU reports {}; compiled targets: {})\n", simd, cpu,
             join(compiled));
  fmt::print("topology: {}\n", topo.line());
  return 0;
}
