// In-process ranks for the loopback transport: run_threads() runs one thread
// per rank, each with its own bootstrap configuration on a fresh job key (its
// loop fabric), and reports what each rank threw.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "tilewire/verbs/bootstrap.hpp"

namespace tw::testing {

struct ThreadResult {
  int rank = 0;
  std::string error;  // what the rank threw; empty when it returned
  bool ok() const { return error.empty(); }
};

// A job key no other test uses (its loop fabric starts empty).
std::string fresh_job_key();

// Runs body(config) for ranks 0..n-1 on threads of this process, with
// config.job_key = job_key (so Device::open("loop", {rank, job_key}) joins
// one fabric). Past `timeout` every rank is killed on the fabric so that
// each wait ends with an error; the join then waits for the bootstrap's own
// deadline (10 s) at most. The fabric stays (its fault counters can be
// read after); loopback::reset(job_key) forgets it.
std::vector<ThreadResult> run_threads(
    int n, const std::string& job_key,
    const std::function<void(const verbs::BootstrapConfig&)>& body,
    std::chrono::seconds timeout = std::chrono::seconds(60));

}  // namespace tw::testing
