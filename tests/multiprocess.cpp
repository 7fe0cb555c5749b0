// run_ranks: a forked local job (support/local_job.hpp) with GoogleTest verdicts.
#include "multiprocess.hpp"

#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <random>

#include "local_job.hpp"
#include "loopback_port.hpp"
#include "tilewire/core/knobs.hpp"

namespace tw::testing {

int free_port() {
  return tools::free_loopback_port();
}

verbs::BootstrapConfig job_config(int r, int n, int port, const std::string& job_key,
                                  std::chrono::seconds timeout) {
  return tools::local_job_config(r, n, port, job_key, timeout);
}

std::string test_transport(int rank) {
  const std::string text = core::knob_text_or("TW_TEST_TRANSPORT", "shm");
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

std::vector<RankResult> run_ranks(int n, const RankBody& body, const RunOptions& options) {
  std::random_device rd;
  const std::string key = options.job_key.empty()
                              ? "test-" + std::to_string(getpid()) + "-" + std::to_string(rd())
                              : options.job_key;
  // A rank's verdict is its GoogleTest result, as its exit status.
  const tools::LocalJob job = tools::fork_local_job(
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
