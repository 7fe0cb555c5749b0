// tw-model's JSON inputs and outputs (model_config.hpp).
#include "tilewire/model/model_config.hpp"

#include <algorithm>
#include <fstream>
#include <functional>
#include <map>

#include "tilewire/core/error.hpp"

namespace tw::model {
namespace {

Json parse_file(const std::string& path, const char* what) {
  std::ifstream in(path);
  if (!in) throw Error(std::string("tw-model: cannot read the ") + what + " file '" + path + "'");
  try {
    return Json::parse(in);
  } catch (const Json::exception& e) {  // a syntax error, or a number past a double (1e400)
    throw Error(std::string("tw-model: the ") + what + " file '" + path +
                "' is not JSON it can read: " + e.what());
  }
}

// Rates, times and sizes of a machine: finite, not negative, and short of
// absurd (a hop of 1e308 us modelled a table of inf).
double number(const Json& j, const std::string& key, const char* where) {
  constexpr double kMost = 1e12;
  if (!j.is_number())
    throw Error(std::string("tw-model: ") + where + " key '" + key + "' must be a number");
  const double d = j.get<double>();
  if (!(d >= 0 && d <= kMost))
    throw Error(std::string("tw-model: ") + where + " key '" + key + "' is " + j.dump() +
                ": expected a number from 0 to 1e12");
  return d;
}

int integer(const Json& v, const std::string& key, const char* where) {
  const double d = number(v, key, where);
  if (d != static_cast<double>(static_cast<long long>(d)) || d < -2e9 || d > 2e9)
    throw Error(std::string("tw-model: ") + where + " key '" + key + "' must be an integer");
  return static_cast<int>(d);
}

}  // namespace

Machine machine_preset(std::string_view name) {
  if (name != "cluster")
    throw Error("tw-model: machine preset '" + std::string(name) +
                "' is unknown (cluster, or a JSON file)");
  Machine m;
  m.name = "cluster: 200 Gb/s links, 1.5 us hop, one core per rank";
  m.net = barrier::model_preset("ib");
  m.net.bw_gbs = 25;  // 200 Gb/s
  return m;
}

Machine machine_from_json(const Json& j, Machine m) {
  if (!j.is_object()) throw Error("tw-model: a machine file must be a JSON object");
  // Each key and where it lands.
  const std::map<std::string, std::function<void(const Json&)>, std::less<>> set{
      {"name",
       [&](const Json& v) {
         if (!v.is_string()) throw Error("tw-model: machine key 'name' must be a string");
         m.name = v.get<std::string>();
       }},
      {"hop_us", [&](const Json& v) { m.net.hop_us = number(v, "hop_us", "machine"); }},
      {"overhead_us",
       [&](const Json& v) { m.net.overhead_us = number(v, "overhead_us", "machine"); }},
      {"link_gbs", [&](const Json& v) { m.net.bw_gbs = number(v, "link_gbs", "machine"); }},
      {"record_bytes",
       [&](const Json& v) { m.net.record_bytes = number(v, "record_bytes", "machine"); }},
      {"switch_us", [&](const Json& v) { m.net.switch_us = number(v, "switch_us", "machine"); }},
      {"cores", [&](const Json& v) { m.net.cores = integer(v, "cores", "machine"); }},
      {"compose_mpx", [&](const Json& v) { m.compose_mpx = number(v, "compose_mpx", "machine"); }},
      {"dt_us", [&](const Json& v) { m.dt_us = number(v, "dt_us", "machine"); }},
      {"dt_packet_bytes",
       [&](const Json& v) { m.dt_packet_bytes = number(v, "dt_packet_bytes", "machine"); }},
      {"dt_fixed_us", [&](const Json& v) { m.dt_fixed_us = number(v, "dt_fixed_us", "machine"); }},
      {"route_ns_per_source",
       [&](const Json& v) { m.route_ns_per_source = number(v, "route_ns_per_source", "machine"); }},
      {"route_ns_per_overlap",
       [&](const Json& v) {
         m.route_ns_per_overlap = number(v, "route_ns_per_overlap", "machine");
       }},
      {"acquire_gbs", [&](const Json& v) { m.acquire_gbs = number(v, "acquire_gbs", "machine"); }},
      {"display_gbs", [&](const Json& v) { m.display_gbs = number(v, "display_gbs", "machine"); }},
      {"connect_us", [&](const Json& v) { m.connect_us = number(v, "connect_us", "machine"); }},
      {"setup_fixed_us",
       [&](const Json& v) { m.setup_fixed_us = number(v, "setup_fixed_us", "machine"); }},
      {"wake_us", [&](const Json& v) { m.wake_us = number(v, "wake_us", "machine"); }},
      {"setup_fixed_us",
       [&](const Json& v) { m.setup_fixed_us = number(v, "setup_fixed_us", "machine"); }},
      {"wake_us", [&](const Json& v) { m.wake_us = number(v, "wake_us", "machine"); }},
      {"bootstrap_gbs",
       [&](const Json& v) { m.bootstrap_gbs = number(v, "bootstrap_gbs", "machine"); }},
      {"handoff_us", [&](const Json& v) { m.handoff_us = number(v, "handoff_us", "machine"); }},
      {"fanout", [&](const Json& v) { m.fanout = integer(v, "fanout", "machine"); }},
      {"slots",
       [&](const Json& v) {
         const int s = integer(v, "slots", "machine");
         if (s <= 0) throw Error("tw-model: machine key 'slots' must be positive");
         m.slots = static_cast<std::size_t>(s);
       }},
      // Provenance: the commands that measured the figures (kept, not read).
      {"measured_by", [](const Json&) {}},
  };
  for (const auto& [k, v] : j.items()) {
    const auto it = set.find(k);
    if (it == set.end()) throw Error("tw-model: machine file has an unknown key '" + k + "'");
    it->second(v);
  }
  check(m);
  return m;
}

Machine read_machine(const std::string& path, const Machine& base) {
  try {
    return machine_from_json(parse_file(path, "machine"), base);
  } catch (const Error& e) {
    throw Error(std::string(e.what()) + " (in " + path + ")");
  }
}

Json machine_json(const Machine& m) {
  return Json{{"name", m.name},
              {"hop_us", m.net.hop_us},
              {"overhead_us", m.net.overhead_us},
              {"link_gbs", m.net.bw_gbs},
              {"record_bytes", m.net.record_bytes},
              {"switch_us", m.net.switch_us},
              {"cores", m.net.cores},
              {"compose_mpx", m.compose_mpx},
              {"dt_us", m.dt_us},
              {"dt_packet_bytes", m.dt_packet_bytes},
              {"dt_fixed_us", m.dt_fixed_us},
              {"route_ns_per_source", m.route_ns_per_source},
              {"route_ns_per_overlap", m.route_ns_per_overlap},
              {"acquire_gbs", m.acquire_gbs},
              {"display_gbs", m.display_gbs},
              {"connect_us", m.connect_us},
              {"setup_fixed_us", m.setup_fixed_us},
              {"wake_us", m.wake_us},
              {"bootstrap_gbs", m.bootstrap_gbs},
              {"handoff_us", m.handoff_us},
              {"fanout", m.fanout},
              {"slots", m.slots}};
}

std::vector<Json> read_reports(const std::string& path, const std::string& who) {
  std::ifstream in(path);
  if (!in) throw Error(who + ": cannot read '" + path + "'");
  std::vector<Json> out;
  std::string text;
  for (int line = 1; std::getline(in, text); ++line) {
    const auto brace = text.find('{');
    if (brace == std::string::npos) continue;  // tw-run's other lines
    try {
      out.push_back(Json::parse(text.substr(brace)));
    } catch (const Json::parse_error& e) {
      std::string why = who;
      why.append(": line ").append(std::to_string(line)).append(" of '").append(path);
      why.append("' is not JSON: ").append(e.what());
      throw Error(why);
    }
    out.back()["line"] = line;
  }
  if (out.empty()) throw Error(who + ": '" + path + "' holds no report");
  return out;
}

double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const std::size_t m = v.size() / 2;
  return v.size() % 2 ? v[m] : (v[m - 1] + v[m]) / 2;
}

Json prediction_json(const Prediction& p) {
  return Json{{"ranks", p.ranks},
              {"exchange", barrier::exchange_name(p.exchange)},
              {"interval_us", p.interval_us},
              {"exchange_us", p.exchange_us},
              {"routing_us", p.routing_us},
              {"acquisition_us", p.acquisition_us},
              {"compositing_us", p.compositing_us},
              {"display_us", p.display_us},
              {"barrier_us", p.barrier_us},
              {"sync_max_us", p.sync_max_us},
              {"dt_fill_us", p.dt_fill_us},
              {"dt_steady_us", p.dt_steady_us},
              {"shared_cores", p.shared_cores},
              {"latency_min_us", p.latency_min_us},
              {"latency_max_us", p.latency_max_us},
              {"serial_us", p.serial_us},
              {"serial_fraction", p.serial_us / p.interval_us},
              {"serial_declared_us", p.serial_declared_us},
              {"serial_declared_fraction", p.serial_declared_us / p.interval_us},
              {"serial_predicted_us", p.serial_predicted_us},
              {"serial_predicted_fraction", p.serial_predicted_us / p.interval_us},
              {"queue_pairs_mesh", p.qps_mesh},
              {"queue_pairs_needed", p.qps_needed},
              {"registered_mesh_bytes", p.registered_mesh_bytes},
              {"registered_needed_bytes", p.registered_needed_bytes},
              {"connect_mesh_us", p.connect_mesh_us},
              {"connect_needed_us", p.connect_needed_us}};
}

}  // namespace tw::model
