// run_ranks: fork, run, collect, kill stragglers.
#include "multiprocess.hpp"

#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <random>

#include "loopback_port.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/core/knobs.hpp"

namespace tw::testing {

int free_port() {
  return tools::free_loopback_port();
}

verbs::BootstrapConfig job_config(int r, int n, int port, const std::string& job_key,
                                  std::chrono::seconds timeout) {
  verbs::BootstrapConfig c;
  c.rank = r;
  c.size = n;
  c.root_host = "127.0.0.1";
  c.root_port = static_cast<std::uint16_t>(port);
  c.job_key = job_key;
  c.timeout = timeout;
  return c;
}

std::string RankResult::describe() const {
  if (exited)
    return "rank " + std::to_string(rank) + " exited with status " + std::to_string(exit_status);
  return "rank " + std::to_string(rank) + " was killed by signal " + std::to_string(signal) + " (" +
         strsignal(signal) + ")";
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
  const int port = free_port();
  std::random_device rd;
  const std::string key = options.job_key.empty()
                              ? "test-" + std::to_string(getpid()) + "-" + std::to_string(rd())
                              : options.job_key;
  std::fflush(stdout);
  std::fflush(stderr);
  std::vector<pid_t> pids;
  for (int r = 0; r < n; ++r) {
    const pid_t pid = fork();
    if (pid < 0) {
      ADD_FAILURE() << "fork failed: " << std::strerror(errno);
      break;
    }
    if (pid == 0) {
      const verbs::BootstrapConfig c = job_config(r, n, port, key, std::chrono::seconds(60));
      int status = 0;
      try {
        body(c);
        status = ::testing::Test::HasFailure() ? 1 : 0;
      } catch (const std::exception& e) {
        std::fprintf(stderr, "rank %d: exception: %s\n", r, e.what());
        status = 2;
      }
      std::fflush(stdout);
      std::fflush(stderr);
      _exit(status);
    }
    pids.push_back(pid);
  }
  std::vector<RankResult> results(pids.size());
  std::vector<pollfd> fds;
  for (pid_t pid : pids)
    fds.push_back({static_cast<int>(syscall(SYS_pidfd_open, pid, 0)), POLLIN, 0});
  const Deadline deadline = Deadline::after(options.timeout);
  std::size_t left = pids.size();
  while (left > 0) {
    const int r = ::poll(fds.data(), fds.size(), deadline.poll_timeout_ms());
    if (r == 0) {
      ADD_FAILURE() << "job did not finish within " << options.timeout.count() << " s; killing it";
      for (std::size_t i = 0; i < pids.size(); ++i) {
        if (fds[i].fd >= 0) kill(pids[i], SIGKILL);
      }
    }
    for (std::size_t i = 0; i < pids.size(); ++i) {
      if (fds[i].fd < 0 || (r != 0 && fds[i].revents == 0)) continue;
      int status = 0;
      if (waitpid(pids[i], &status, r == 0 ? 0 : WNOHANG) != pids[i]) continue;
      ::close(fds[i].fd);
      fds[i].fd = -1;
      --left;
      results[i].rank = static_cast<int>(i);
      results[i].exited = WIFEXITED(status);
      results[i].exit_status = WIFEXITED(status) ? WEXITSTATUS(status) : 0;
      results[i].signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
    }
  }
  return results;
}

void expect_all_ok(const std::vector<RankResult>& results) {
  for (const RankResult& r : results)
    EXPECT_TRUE(r.ok()) << r.describe();
}

}  // namespace tw::testing
