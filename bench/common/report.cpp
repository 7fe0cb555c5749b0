// Statistics and report formatting for the benchmarks.
#include "report.hpp"

#include <sys/utsname.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <numeric>
#include <thread>

namespace tw::bench {

Stats summarize(std::vector<double> s, std::size_t drop_first) {
  Stats st;
  if (drop_first >= s.size()) return st;
  s.erase(s.begin(), s.begin() + static_cast<std::ptrdiff_t>(drop_first));
  std::sort(s.begin(), s.end());
  st.count = s.size();
  st.min = s.front();
  st.max = s.back();
  const auto at = [&](double q) {
    const std::size_t i = std::min(
        s.size() - 1, static_cast<std::size_t>(std::ceil(q * static_cast<double>(s.size()))) - 1);
    return s[i];
  };
  st.median = s.size() % 2 == 1 ? s[s.size() / 2] : 0.5 * (s[s.size() / 2 - 1] + s[s.size() / 2]);
  st.p99 = at(0.99);
  st.p999 = at(0.999);
  st.mean = std::accumulate(s.begin(), s.end(), 0.0) / static_cast<double>(s.size());
  double var = 0;
  for (double x : s)
    var += (x - st.mean) * (x - st.mean);
  st.stdev = std::sqrt(var / static_cast<double>(s.size()));
  return st;
}

std::string host_line() {
  char host[256] = {};
  gethostname(host, sizeof(host) - 1);
  std::string cpu = "unknown CPU";
  std::ifstream f("/proc/cpuinfo");
  for (std::string line; std::getline(f, line);) {
    if (line.rfind("model name", 0) == 0) {
      cpu = line.substr(line.find(':') + 2);
      break;
    }
  }
  utsname u{};
  uname(&u);
  return std::string(host) + " | " + cpu + " | " +
         std::to_string(std::thread::hardware_concurrency()) + " CPUs | Linux " + u.release;
}

namespace {
constexpr const char* kRule =
    "----------------------------------------------------------------------------------------------"
    "-----------------";
}

void print_header(const RunInfo& info, bool bandwidth) {
  std::printf("%s\n", kRule);
  std::printf("                    %s: %s\n", info.program.c_str(), info.test.c_str());
  std::printf(" Transport    : %s\n", info.transport.c_str());
  std::printf(" Device       : %s\n", info.device.c_str());
  std::printf(" Path MTU     : %s\n", info.mtu.c_str());
  std::printf(" Core binding : %s\n", info.binding.c_str());
  std::printf(" Host         : %s\n", host_line().c_str());
  if (!info.clock.empty()) std::printf(" Clock        : %s\n", info.clock.c_str());
  if (!info.poll.empty()) std::printf(" Poll         : %s\n", info.poll.c_str());
  if (!info.extra.empty()) std::printf(" Settings     : %s\n", info.extra.c_str());
  std::printf("%s\n", kRule);
  if (!info.columns.empty()) {
    std::printf(" %s\n", info.columns.c_str());
  } else if (bandwidth) {
    std::printf(
        " #bytes     #iterations    BW average[MB/sec]   BW average[GB/sec]   MsgRate[Mpps]   "
        "t_typical[usec]   t_p99[usec]\n");
  } else {
    std::printf(
        " #bytes #iterations    t_min[usec]    t_max[usec]  t_typical[usec]    t_avg[usec]    "
        "t_stdev[usec]   99%% percentile[usec]   99.9%% percentile[usec]\n");
  }
}

void print_latency_row(std::size_t bytes, std::size_t iterations, const Stats& s) {
  std::printf(" %-7zu %-10zu %-14.2f %-14.2f %-16.2f %-14.2f %-16.2f %-22.2f %-.2f\n", bytes,
              iterations, s.min, s.max, s.median, s.mean, s.stdev, s.p99, s.p999);
  std::fflush(stdout);
}

void print_bandwidth_row(std::size_t bytes, std::size_t iterations, double seconds,
                         const Stats& s) {
  const double mb = static_cast<double>(bytes) * static_cast<double>(iterations) / seconds / 1e6;
  std::printf(" %-10zu %-14zu %-20.2f %-20.3f %-15.4f %-17.3f %.3f\n", bytes, iterations, mb,
              mb / 1e3, static_cast<double>(iterations) / seconds / 1e6, s.median, s.p99);
  std::fflush(stdout);
}

void print_footer() {
  std::printf("%s\n", kRule);
}

Json json_latency_row(std::size_t bytes, std::size_t iterations, const Stats& s) {
  return Json{{"bytes", bytes},        {"iterations", iterations}, {"t_min_us", s.min},
              {"t_max_us", s.max},     {"t_typical_us", s.median}, {"t_avg_us", s.mean},
              {"t_stdev_us", s.stdev}, {"t_p99_us", s.p99},        {"t_p999_us", s.p999}};
}

Json json_bandwidth_row(std::size_t bytes, std::size_t iterations, double seconds, const Stats& s) {
  const double bps = static_cast<double>(bytes) * static_cast<double>(iterations) / seconds;
  return Json{{"bytes", bytes},
              {"iterations", iterations},
              {"seconds", seconds},
              {"bw_avg_MBps", bps / 1e6},
              {"bw_avg_GBps", bps / 1e9},
              {"msg_rate_Mpps", static_cast<double>(iterations) / seconds / 1e6},
              {"t_msg_typical_us", s.median},
              {"t_msg_p99_us", s.p99}};
}

Json json_report(const RunInfo& info) {
  Json doc{{"program", info.program}, {"test", info.test}, {"transport", info.transport},
           {"device", info.device},   {"mtu", info.mtu},   {"binding", info.binding},
           {"host", host_line()}};
  if (!info.clock.empty()) doc["clock"] = info.clock;
  if (!info.poll.empty()) doc["poll"] = info.poll;
  doc["settings"] = info.extra;
  doc["results"] = Json::array();
  return doc;
}

void emit_latency_row(Json& doc, bool json, std::size_t bytes, std::size_t iterations,
                      const Stats& s, const std::string& poll) {
  if (json) {
    Json row = json_latency_row(bytes, iterations, s);
    if (!poll.empty()) row["poll"] = poll;
    doc["results"].push_back(std::move(row));
  } else {
    print_latency_row(bytes, iterations, s);
    if (!poll.empty()) std::printf("   poll: %s\n", poll.c_str());
  }
}

void emit_bandwidth_row(Json& doc, bool json, std::size_t bytes, std::size_t iterations,
                        double seconds, const Stats& s) {
  if (json) {
    doc["results"].push_back(json_bandwidth_row(bytes, iterations, seconds, s));
  } else {
    print_bandwidth_row(bytes, iterations, seconds, s);
  }
}

void print_barrier_header() {
  std::printf(" %-15s %3s %6s %11s %12s %14s %12s %12s\n", "algorithm", "k", "ranks", "iterations",
              "t_min[usec]", "t_median[usec]", "t_avg[usec]", "t_p99[usec]");
}

void emit_barrier_row(Json& doc, bool json, const std::string& algorithm, const std::string& k,
                      int ranks, const Stats& s) {
  if (json) {
    doc["results"].push_back(Json{{"algorithm", algorithm},
                                  {"k", k},
                                  {"ranks", ranks},
                                  {"iterations", s.count},
                                  {"t_min_us", s.min},
                                  {"t_median_us", s.median},
                                  {"t_avg_us", s.mean},
                                  {"t_p99_us", s.p99}});
  } else {
    std::printf(" %-15s %3s %6d %11zu %12.2f %14.2f %12.2f %12.2f\n", algorithm.c_str(), k.c_str(),
                ranks, s.count, s.min, s.median, s.mean, s.p99);
    std::fflush(stdout);
  }
}

std::vector<std::size_t> all_sizes() {
  std::vector<std::size_t> v;
  for (std::size_t s = 2; s <= (8U << 20); s *= 2)
    v.push_back(s);
  return v;
}

}  // namespace tw::bench
