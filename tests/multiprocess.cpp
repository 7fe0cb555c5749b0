// run_ranks: a forked local job (support/local_job.hpp) with GoogleTest verdicts.
#include "multiprocess.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <optional>
#include <random>
#include <string>

#include "local_job.hpp"
#include "loopback_port.hpp"
#include "program_knobs.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/core/knobs.hpp"

namespace tw::testing {

int free_port() {
  return support::free_loopback_port();
}

verbs::BootstrapConfig job_config(int r, int n, int port, const std::string& job_key,
                                  std::chrono::seconds timeout) {
  return support::local_job_config(r, n, port, job_key, timeout);
}

std::string test_transport(int rank) {
  const std::string text = support::program_knob_text("TW_TEST_TRANSPORT").value_or("shm");
  const char* v = text.c_str();
  std::vector<std::string> parts;
  std::string cur;
  for (const char* p = v;; ++p) {
    if (*p == ',' || *p == '\0') {
      parts.push_back(cur);
      cur.clear();
      if (*p == '\0') break;
    } else {
      cur += *p;
    }
  }
  return parts[static_cast<std::size_t>(rank) % parts.size()];
}

namespace {

// TW_TEST_SPLIT=i/h with TW_TEST_ROOT=host:port: this is host i of h, each
// running the same tests in the same order (the two-guest soft-RoCE suite).
// Every job takes the next port from TW_TEST_ROOT's and a key both hosts
// derive alike, and this host forks the ranks r with r % h == i.
struct Split {
  int index = 0, hosts = 1;
  std::string root_host;
  int base_port = 0;
};
std::optional<Split> split_from_environment() {
  const auto s = support::program_knob_text("TW_TEST_SPLIT");
  if (!s) return std::nullopt;
  const auto root = support::program_knob_text("TW_TEST_ROOT");
  Split sp;
  const auto slash = s->find('/');
  const auto colon = root ? root->rfind(':') : std::string::npos;
  if (slash == std::string::npos || colon == std::string::npos)
    throw Error("TW_TEST_SPLIT='" + *s + "' needs the form i/h and TW_TEST_ROOT host:port");
  sp.index = std::stoi(s->substr(0, slash));
  sp.hosts = std::stoi(s->substr(slash + 1));
  sp.root_host = root->substr(0, colon);
  sp.base_port = std::stoi(root->substr(colon + 1));
  if (sp.hosts < 1 || sp.index < 0 || sp.index >= sp.hosts)
    throw Error("TW_TEST_SPLIT='" + *s + "': host index outside 0..h-1");
  return sp;
}

const std::optional<Split>& split_of_this_run() {
  static const std::optional<Split> split = split_from_environment();
  return split;
}

}  // namespace

bool rank_is_local(int r) {
  const auto& split = split_of_this_run();
  return !split || r % split->hosts == split->index;
}

std::vector<RankResult> run_ranks(int n, const RankBody& body, const RunOptions& options) {
  const auto& split = split_of_this_run();
  static int jobs = 0;  // jobs started by this process, the same count on every host
  if (split) {
    const int k = jobs++;
    support::JobPart part{{}, split->root_host, split->base_port + k % 20000};
    for (int r = 0; r < n; ++r)
      if (r % split->hosts == split->index) part.ranks.push_back(r);
    const support::LocalJob job = support::fork_job_part(
        n, part,
        [&](const verbs::BootstrapConfig& c) {
          body(c);
          return ::testing::Test::HasFailure() ? 1 : 0;
        },
        options.timeout, std::chrono::seconds(60), "split-" + std::to_string(k));
    if (!job.started) ADD_FAILURE() << "a fork failed";
    if (job.timed_out)
      ADD_FAILURE() << "job did not finish within " << options.timeout.count() << " s; killed it";
    return job.ranks;
  }
  std::random_device rd;
  const std::string key = options.job_key.empty()
                              ? "test-" + std::to_string(getpid()) + "-" + std::to_string(rd())
                              : options.job_key;
  // A rank's verdict is its GoogleTest result, as its exit status.
  const support::LocalJob job = support::fork_local_job(
      n,
      [&](const verbs::BootstrapConfig& c) {
        body(c);
        return ::testing::Test::HasFailure() ? 1 : 0;
      },
      options.timeout, std::chrono::seconds(60), key);
  if (!job.started) ADD_FAILURE() << "a fork failed";
  if (job.timed_out)
    ADD_FAILURE() << "job did not finish within " << options.timeout.count() << " s; killed it";
  return job.ranks;
}

void expect_all_ok(const std::vector<RankResult>& results) {
  for (const RankResult& r : results)
    EXPECT_TRUE(r.ok()) << r.describe();
}

}  // namespace tw::testing
