// A whole job of N real processes of this program on this host, started
// from one command: fork_local_job() forks one child per rank with its own
// bootstrap configuration (what tw-run's ranks get from the environment),
// runs a body there, and collects every exit, killing stragglers at the
// deadline. The tests' run_ranks and the tools that sweep job sizes
// (tw-accuracy --frame) ride on it.
#pragma once

#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include "tilewire/verbs/bootstrap.hpp"

namespace tw::support {

struct RankExit {
  int rank = 0;
  bool exited = false;  // exited normally
  int exit_status = 0;  // when exited
  int signal = 0;       // when killed
  bool ok() const { return exited && exit_status == 0; }
  std::string describe() const;
};

struct LocalJob {
  std::vector<RankExit> ranks;
  bool timed_out = false;  // stragglers were killed at the deadline
  bool started = true;     // false: a fork failed (the ranks started were killed)
};

// A rank's body: its configuration in, its exit status out. An exception
// escaping it exits with status 2 after printing its message.
using RankMain = std::function<int(const verbs::BootstrapConfig&)>;

// Rank r of an n-rank job whose root listens on 127.0.0.1:port.
verbs::BootstrapConfig local_job_config(int r, int n, int port, const std::string& job_key,
                                        std::chrono::seconds timeout);

// Runs `n` ranks of `body` as forked children; the whole job has `timeout`
// (its ranks' bootstrap gets `rank_timeout`). An empty key draws a fresh one.
LocalJob fork_local_job(int n, const RankMain& body, std::chrono::seconds timeout,
                        std::chrono::seconds rank_timeout = std::chrono::seconds(60),
                        std::string job_key = {});

// This host's part of a job spread over several: the ranks listed, the
// root (rank 0, wherever it runs) at root_host:port. The other hosts run
// the same call with their ranks. RankExit::rank is the job's rank.
struct JobPart {
  std::vector<int> ranks;
  std::string root_host;
  int port = 0;
};
LocalJob fork_job_part(int n, const JobPart& part, const RankMain& body,
                       std::chrono::seconds timeout, std::chrono::seconds rank_timeout,
                       const std::string& job_key);

}  // namespace tw::support
