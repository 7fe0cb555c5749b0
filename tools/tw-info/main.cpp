// tw-info: what tilewire can use on this host (like ibv_devinfo + ucx_info -d):
// transports, RDMA devices and their RoCE v2 GIDs, the compositor's kernel
// level, the hwloc topology and every TW_* knob with its value and source.
#include <fmt/core.h>

#include <CLI/CLI.hpp>
#include <exception>
#include <nlohmann/json.hpp>

#include "cli.hpp"
#include "tilewire/compositor/simd.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/probe.hpp"
#include "topology.hpp"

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

// The level the kernels run: TW_KERNEL_LEVEL's error, if any, is shown too.
std::string kernel_level() {
  using namespace tw::compositor;
  try {
    return std::string(kernel_level_name(configured_kernel_level()));
  } catch (const std::exception& e) {
    return std::string(kernel_level_name(best_kernel_level())) + " (" + e.what() + ")";
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "tw-info: transports, RDMA devices, kernel level, topology and knobs tilewire sees here"};
  bool json = false;
  app.add_flag("--json", json, "machine-readable output");
  tw::cli::harden(app, "tw-info");
  CLI11_PARSE(app, argc, argv);

  const auto transports = tw::verbs::transports_built();
  const auto probe = tw::verbs::probe_ibverbs();
  const std::string level = kernel_level();
  const std::string cpu = tw::compositor::cpu_simd_level();
  std::vector<std::string> runnable;
  for (const auto l : tw::compositor::runnable_kernel_levels())
    runnable.emplace_back(tw::compositor::kernel_level_name(l));
  const auto topo = tw::tools::topology_summary();
  const std::string chosen = auto_choice();
  const auto knobs = tw::core::knob_states();
  const auto unknown = tw::core::unknown_knobs();

  if (json) {
    using nlohmann::ordered_json;
    ordered_json j;
    j["version"] = TW_VERSION;
    j["transports"] = transports;
    ordered_json ib;
    ib["available"] = probe.available;
    if (!probe.available) {
      ib["reason"] = probe.reason;
      ib["errno"] = probe.error;
    }
    ib["devices"] = ordered_json::array();
    for (const auto& d : probe.devices) {
      ordered_json dev{{"name", d.name}, {"node_guid", d.node_guid}, {"max_qp", d.max_qp}};
      dev["ports"] = ordered_json::array();
      for (const auto& p : d.ports) {
        ordered_json port{{"port", p.port},
                          {"state", p.state},
                          {"active_mtu", p.active_mtu},
                          {"link_layer", p.link_layer},
                          {"lid", p.lid}};
        port["gids"] = ordered_json::array();
        for (const auto& g : p.gids)
          port["gids"].push_back({{"index", g.index}, {"gid", g.gid}, {"type", g.type}});
        dev["ports"].push_back(std::move(port));
      }
      ib["devices"].push_back(std::move(dev));
    }
    j["ibverbs"] = std::move(ib);
    j["auto"] = chosen;
    j["kernels"] = {{"level", level}, {"cpu", cpu}, {"runnable", runnable}};
    j["topology"] = {{"packages", topo.packages},
                     {"cores", topo.cores},
                     {"pus", topo.pus},
                     {"numa_nodes", topo.numa_nodes}};
    j["knobs"] = ordered_json::array();
    for (const auto& k : knobs)
      j["knobs"].push_back({{"name", k.knob->name},
                            {"value", k.value},
                            {"source", k.source},
                            {"reader", k.knob->reader},
                            {"help", k.knob->help}});
    j["unknown_knobs"] = unknown;
    fmt::print("{}\n", j.dump());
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
  fmt::print("compositor kernels: {} (CPU reports {}; runnable here: {})\n", level, cpu,
             join(runnable));
  fmt::print("topology: {}\n", topo.line());
  fmt::print("knobs:\n");
  for (const auto& k : knobs)
    fmt::print("  {} = {} [{}]: {}\n", k.knob->name, k.value, k.source, k.knob->help);
  for (const auto& u : unknown)
    fmt::print("  {} is set, but tilewire has no such knob (a typo?)\n", u);
  return 0;
}
