// Benchmark statistics and perftest-style reports shared by the bench/
// programs, so tw-pingpong, shm_floor and mpi_pingpong print rows that can be
// compared line by line (and JSON with the same field names).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace tw::bench {

// perftest's statistics: t_typical is the median.
struct Stats {
  std::size_t count = 0;
  double min = 0, max = 0, median = 0, mean = 0, stdev = 0, p99 = 0, p999 = 0;
};
// Samples in any unit; `drop_first` warm-up samples are discarded first.
Stats summarize(std::vector<double> samples, std::size_t drop_first = 0);

// What a report says it ran on.
struct RunInfo {
  std::string program;    // "tw-pingpong"
  std::string test;       // "RDMA_Write_With_Imm latency"
  std::string transport;  // "shm", "ibverbs", "MPI"
  std::string device;     // device description
  std::string mtu;        // "1024" or "-"
  std::string binding;    // this rank's and the peer's core
  std::string clock;      // how the samples were timed (lap_clock.hpp), or empty
  std::string poll;       // how the receive poll's pauses are chosen (poll_pauses.hpp), or empty
  std::string extra;      // anything else worth a header line
  std::string columns;    // the rows' column line, when not perftest's
};
std::string host_line();  // hostname, CPU model, cores, kernel

void print_header(const RunInfo& info, bool bandwidth);
void print_latency_row(std::size_t bytes, std::size_t iterations, const Stats& half_rtt_us);
void print_bandwidth_row(std::size_t bytes, std::size_t iterations, double seconds,
                         const Stats& per_msg_us);
void print_footer();

// JSON keeps the fields in the order written, so a report reads like its text.
using Json = nlohmann::ordered_json;

// A report document: what it ran on (program, test, transport, device, MTU,
// binding, host, settings), then "results": one row per size (units in the
// field names).
Json json_report(const RunInfo& info);
Json json_latency_row(std::size_t bytes, std::size_t iterations, const Stats& half_rtt_us);
Json json_bandwidth_row(std::size_t bytes, std::size_t iterations, double seconds,
                        const Stats& per_msg_us);

// One row, as text or (json) appended to doc["results"].
// `poll`: the row's receive poll (PollPauses::describe()), when it has one.
void emit_latency_row(Json& doc, bool json, std::size_t bytes, std::size_t iterations,
                      const Stats& s, const std::string& poll = {});
void emit_bandwidth_row(Json& doc, bool json, std::size_t bytes, std::size_t iterations,
                        double seconds, const Stats& s);
// Barrier rows (tw-barrier, mpi_barrier): header, then one row per algorithm.
void print_barrier_header();
void emit_barrier_row(Json& doc, bool json, const std::string& algorithm, const std::string& k,
                      int ranks, const Stats& s);

// Sizes of --all: 2 B .. 8 MiB, powers of two (perftest's -a).
std::vector<std::size_t> all_sizes();

}  // namespace tw::bench
