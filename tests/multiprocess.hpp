// Multi-rank tests with real processes: run_ranks() forks one child per rank,
// each with its own bootstrap configuration (the same variables tw-run sets),
// runs the body there and reports its GoogleTest verdict as the exit status.
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <functional>
#include <string>
#include <vector>

#include "local_job.hpp"
#include "tilewire/verbs/bootstrap.hpp"

namespace tw::testing {

// How one rank ended (exit status 0: its GoogleTest assertions held).
using RankResult = support::RankExit;

struct RunOptions {
  std::chrono::seconds timeout{120};  // the whole job; stragglers are killed and fail
  std::string job_key;                // empty: a fresh key per job
};

// Body of one rank: gets its bootstrap configuration (rank, size, root,
// key). GoogleTest assertions inside it count; an escaping exception fails
// the rank with its message.
using RankBody = std::function<void(const verbs::BootstrapConfig&)>;

std::vector<RankResult> run_ranks(int n, const RankBody& body, const RunOptions& options = {});

// Whether run_ranks forks rank r on this host: always, unless the ranks are
// split over several hosts (TW_TEST_SPLIT); what shares memory across a
// fork (an arrival board) sees only these.
bool rank_is_local(int r);

// Expects every rank to succeed, naming the ones that did not.
void expect_all_ok(const std::vector<RankResult>& results);

// The transport the multi-rank tests use: TW_TEST_TRANSPORT, else "shm". The
// soft-RoCE suite sets it to an ibverbs URI; a per-rank list separated by
// commas gives rank r the r-th URI (one rxe device per rank).
std::string test_transport(int rank);

// A TCP port on 127.0.0.1 that was free a moment ago (for a bootstrap root).
int free_port();

// Rank r of an n-rank job whose root listens on 127.0.0.1:port.
verbs::BootstrapConfig job_config(int r, int n, int port, const std::string& job_key,
                                  std::chrono::seconds timeout);

}  // namespace tw::testing
