// Benchmark statistics and perftest-style reports shared by the bench/
// programs, so tw-pingpong, shm_floor and mpi_pingpong print rows that can be
// compared line by line (and JSON with the same field names).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "json.hpp"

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
  std::string extra;      // anything else worth a header line
};
std::string host_line();  // hostname, CPU model, cores, kernel

void print_header(const RunInfo& info, bool bandwidth);
void print_latency_row(std::size_t bytes, std::size_t iterations, const Stats& half_rtt_us);
void print_bandwidth_row(std::size_t bytes, std::size_t iterations, double seconds,
                         const Stats& per_msg_us);
void print_footer();

// JSON rows with named fields (units in the names).
void json_latency_row(tools::JsonWriter& w, std::size_t bytes, std::size_t iterations,
                      const Stats& half_rtt_us);
void json_bandwidth_row(tools::JsonWriter& w, std::size_t bytes, std::size_t iterations,
                        double seconds, const Stats& per_msg_us);
void json_run_info(tools::JsonWriter& w, const RunInfo& info);

// One row, as text or (json) into w.
void emit_latency_row(tools::JsonWriter& w, bool json, std::size_t bytes, std::size_t iterations,
                      const Stats& s);
void emit_bandwidth_row(tools::JsonWriter& w, bool json, std::size_t bytes, std::size_t iterations,
                        double seconds, const Stats& s);
// Barrier rows (tw-barrier, mpi_barrier): header, then one row per algorithm.
void print_barrier_header();
void emit_barrier_row(tools::JsonWriter& w, bool json, const std::string& algorithm,
                      const std::string& k, int ranks, const Stats& s);

// Sizes of --all: 2 B .. 8 MiB, powers of two (perftest's -a).
std::vector<std::size_t> all_sizes();

}  // namespace tw::bench
