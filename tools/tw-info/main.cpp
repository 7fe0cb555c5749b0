// tw-info: what tilewire can use on this host (like ibv_devinfo + ucx_info -d):
// transports, RDMA devices and their RoCE v2 GIDs, the compositor's kernel
// level, the hwloc topology and every TW_* knob with its value and source
// (the library's, then the tools', benchmarks' and tests' own).
// --knobs-markdown prints both knob tables as the README has them.
#include <fmt/core.h>

#include <CLI/CLI.hpp>
#include <exception>
#include <nlohmann/json.hpp>
#include <span>

#include "cli.hpp"
#include "program_knobs.hpp"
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

// One table as Markdown rows: defaults as the table states them, not as
// this environment sets them (the README's table is generated from this).
void print_markdown(std::span<const tw::core::Knob> table) {
  fmt::print("| variable | default | read by | what |\n|---|---|---|---|\n");
  for (const auto& k : table) {
    std::string what(k.help);
    if (k.kind == tw::core::KnobKind::choice) {
      std::string one_of;
      for (const char ch : k.choices)
        one_of += ch == '|' ? std::string("`, `") : std::string(1, ch);
      what += ": `" + one_of + "`";
    }
    const std::string def = tw::core::default_text(k);
    fmt::print("| `{}` | {} | {} | {} |\n", k.name, def.empty() ? "unset" : def, k.reader, what);
  }
}

nlohmann::ordered_json knobs_json(const std::vector<tw::core::KnobState>& states) {
  auto out = nlohmann::ordered_json::array();
  for (const auto& k : states)
    out.push_back({{"name", k.knob->name},
                   {"value", k.value},
                   {"source", k.source},
                   {"default", tw::core::default_text(*k.knob)},
                   {"reader", k.knob->reader},
                   {"help", k.knob->help}});
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "tw-info: transports, RDMA devices, kernel level, topology and knobs tilewire sees here"};
  bool json = false;
  bool markdown = false;
  app.add_flag("--json", json, "machine-readable output");
  app.add_flag("--knobs-markdown", markdown,
               "the knob tables as Markdown (what tools/update-readme-knobs puts in README.md)");
  tw::support::cli::harden(app, "tw-info");
  CLI11_PARSE(app, argc, argv);
  if (markdown) {
    fmt::print("The library's:\n\n");
    print_markdown(tw::core::knobs());
    fmt::print("\nThe benchmarks' and the test suites' (`support/program_knobs.cpp`):\n\n");
    print_markdown(tw::support::program_knobs());
    return 0;
  }

  const auto transports = tw::verbs::transports_built();
  const auto probe = tw::verbs::probe_ibverbs();
  const std::string level = kernel_level();
  const std::string cpu = tw::compositor::cpu_simd_level();
  std::vector<std::string> runnable;
  for (const auto l : tw::compositor::runnable_kernel_levels())
    runnable.emplace_back(tw::compositor::kernel_level_name(l));
  const auto topo = tw::support::topology_summary();
  const std::string chosen = auto_choice();
  const auto knobs = tw::core::knob_states();
  const auto program_knobs = tw::core::knob_states(tw::support::program_knobs());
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
    j["knobs"] = knobs_json(knobs);
    j["program_knobs"] = knobs_json(program_knobs);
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
  fmt::print("the benchmarks' and test suites' knobs:\n");
  for (const auto& k : program_knobs)
    fmt::print("  {} = {} [{}]: {}\n", k.knob->name, k.value, k.source, k.knob->help);
  for (const auto& u : unknown)
    fmt::print("  {} is set, but tilewire has no such knob (a typo?)\n", u);
  return 0;
}
