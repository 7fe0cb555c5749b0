// A machine file from benchmark reports (measured_fit.hpp).
#include "tilewire/model/measured_fit.hpp"

#include <algorithm>
#include <cstdio>
#include <fstream>
#include <map>
#include <vector>

#include "tilewire/core/error.hpp"
#include "tilewire/model/model_config.hpp"
#include "tilewire/model/scenes.hpp"

namespace tw::model {
namespace {

double median(std::vector<double> v, const std::string& what) {
  if (v.empty()) throw Error("tw-model --fit: no figure for " + what);
  return median_of(std::move(v));
}

std::vector<Json> reports(const std::string& path) {
  return read_reports(path, "tw-model --fit");
}

// The wake-up of ranks that outnumber the cores: from the full overlap
// frames at the smallest such N, what their compositing took on the cores
// beyond the packet-stages, per received packet. 0 when no frame ran
// oversubscribed.
double fit_wake_us(const std::vector<Json>& frames, const Machine& m) {
  if (m.net.cores <= 0) return 0;
  int smallest = 0;
  for (const Json& r : frames) {
    const int n = r.value("ranks", 0);
    if (r.value("layout", "") == "full" && r.value("displays", "1x1") == "1x1" && n > m.net.cores &&
        (smallest == 0 || n < smallest))
      smallest = n;
  }
  if (smallest == 0) return 0;
  std::vector<double> w;
  for (const Json& r : frames) {
    if (r.value("ranks", 0) != smallest || r.value("layout", "") != "full" ||
        r.value("displays", "1x1") != "1x1" || !r.contains("composite_us_median"))
      continue;
    const Scene s = scene_of_report(r);
    const LayoutShape sh = shape_for(layout_of_report(r), smallest, s);
    if (sh.receives_total == 0) continue;
    // The packet-stages as the model counts them (no wake-ups), then the rest.
    const Prediction p = predict(m, s, sh);
    const double cpu = r["composite_us_median"].get<double>() * m.net.cores;
    w.push_back(std::max(0.0, (cpu - p.stage_work_us) / double(sh.receives_total)));
  }
  return w.empty() ? 0 : median(w, "the wake-up");
}

}  // namespace

RouteFit fit_router(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error("tw-model --fit: cannot read '" + path + "'");
  Json j;
  try {
    j = Json::parse(in);
  } catch (const Json::parse_error& e) {
    throw Error("tw-model --fit: '" + path + "' is not JSON: " + e.what());
  }
  // Normal equations of t = a s + b o.
  double ss = 0, so = 0, oo = 0, ts = 0, to = 0;
  RouteFit f;
  for (const Json& b : j.value("benchmarks", Json::array())) {
    const std::string name = b.value("name", "");
    int sources = 0;
    if (name.rfind("BM_RouteOneRank/", 0) != 0 ||
        std::sscanf(name.c_str(), "BM_RouteOneRank/sources:%d", &sources) != 1 ||
        !b.contains("overlaps") || b.value("time_unit", "") != "us")
      continue;
    const double s = sources, o = b["overlaps"].get<double>(), t = b["real_time"].get<double>();
    ss += s * s, so += s * o, oo += o * o, ts += t * s, to += t * o;
    ++f.rows;
  }
  const double det = ss * oo - so * so;
  if (f.rows < 2 || det <= 0)
    throw Error("tw-model --fit: '" + path +
                "' needs two BM_RouteOneRank rows (us, with the overlaps counter) that differ");
  f.ns_per_source = std::max(0.0, (ts * oo - to * so) / det * 1e3);
  f.ns_per_overlap = std::max(0.0, (to * ss - ts * so) / det * 1e3);
  return f;
}

Machine fit_machine(const FitInputs& in) {
  Machine m;
  m.net = barrier::model_preset(in.transport);
  if (in.transport != "shm" && in.transport != "rxe" && in.transport != "ib")
    throw Error("tw-model --fit: transport '" + in.transport + "' is not shm, rxe or ib");
  m.net.cores = in.cores;
  // Oversubscribed ranks' wake-up: fitted on this host's barrier
  // (barrier/exchange_model.hpp); the guest's ranks each have a vCPU.
  m.net.switch_us = in.transport == "shm" ? 5.0 : 0;
  std::vector<double> dt, barrier2, kernel, copy;
  std::vector<Json> frames;
  // dt at each packet size measured: the largest is the reference, the
  // line through the smallest and it gives the fixed part.
  std::map<double, std::vector<double>> dt_by_size;
  for (const Json& r : reports(in.dir + "/latency.jsonl"))
    if (r.contains("dt_us")) {
      dt.push_back(r["dt_us"].get<double>());
      dt_by_size[r.value("packet_bytes", 0.0)].push_back(r["dt_us"].get<double>());
    }
  for (const Json& r : reports(in.dir + "/barrier.jsonl")) {
    if (r.value("ranks", 0) != 2) continue;
    for (const Json& row : r.value("results", Json::array()))
      if (row.value("algorithm", "") == "tree" && row.value("k", "") == "4")
        barrier2.push_back(row["t_median_us"].get<double>());
  }
  // Set-up against connected peers: least squares, setup = fixed + peers * connect.
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  for (const Json& r : frames = reports(in.dir + "/frames.jsonl")) {
    if (r.contains("kernel_mpx_per_s")) kernel.push_back(r["kernel_mpx_per_s"].get<double>());
    if (r.contains("copy_gbs")) copy.push_back(r["copy_gbs"].get<double>());
    const double peers = r.value("connected_peers_max", 0.0);
    if (peers <= 0 || !r.contains("setup_us")) continue;
    // Peers connect in the first frame that needs them: its excess over a
    // steady frame is connection set-up too.
    const double y =
        r["setup_us"].get<double>() +
        std::max(0.0, r.value("first_frame_us", 0.0) - r.value("frame_us_median", 0.0));
    n += 1, sx += peers, sy += y, sxx += peers * peers, sxy += peers * y;
  }
  (void)median(dt, "dt (latency.jsonl: tw-pipeline --mode latency --json)");
  const auto& [big, at_big] = *dt_by_size.rbegin();
  m.dt_us = median(at_big, "dt");
  m.dt_packet_bytes = big;
  if (dt_by_size.size() > 1 && big > dt_by_size.begin()->first) {
    const auto& [small, at_small] = *dt_by_size.begin();
    const double slope = (m.dt_us - median(at_small, "dt")) / (big - small);
    m.dt_fixed_us = std::clamp(m.dt_us - slope * big, 0.0, m.dt_us);
  }
  m.net.hop_us = std::max(
      0.0, median(barrier2, "the 2-rank tree barrier, k = 4 (barrier.jsonl)") - m.net.overhead_us);
  m.compose_mpx = median(kernel, "the kernel rate (frames.jsonl: kernel_mpx_per_s)");
  // On shm a write is a copy; a device's link keeps its preset rate.
  if (in.transport == "shm") m.net.bw_gbs = median(copy, "the copy rate (frames.jsonl)");
  if (n == 0)
    throw Error(
        "tw-model --fit: no figure for set-up per peer (frames.jsonl: setup_us, "
        "connected_peers_max)");
  const double det = n * sxx - sx * sx;
  if (det > 1e-9) {
    m.connect_us = std::max(0.0, (n * sxy - sx * sy) / det);
    m.setup_fixed_us = std::max(0.0, (sy - m.connect_us * sx) / n);
  } else {
    m.connect_us = sy / sx;  // one peer count only: all of it per peer
  }
  m.wake_us = fit_wake_us(frames, m);
  const RouteFit rf = fit_router(in.dir + "/router.json");
  m.route_ns_per_source = rf.ns_per_source;
  m.route_ns_per_overlap = rf.ns_per_overlap;
  m.name = in.transport + " (measured: " + in.dir + ")";
  check(m);
  return m;
}

}  // namespace tw::model
