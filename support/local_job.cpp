// fork_local_job: fork, run, collect, kill stragglers.
#include "local_job.hpp"

#include <poll.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <exception>
#include <random>

#include "loopback_port.hpp"
#include "tilewire/core/clock.hpp"

namespace tw::support {

std::string RankExit::describe() const {
  if (exited)
    return "rank " + std::to_string(rank) + " exited with status " + std::to_string(exit_status);
  return "rank " + std::to_string(rank) + " was killed by signal " + std::to_string(signal) + " (" +
         strsignal(signal) + ")";
}

verbs::BootstrapConfig local_job_config(int r, int n, int port, const std::string& job_key,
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

LocalJob fork_local_job(int n, const RankMain& body, std::chrono::seconds timeout,
                        std::chrono::seconds rank_timeout, std::string job_key) {
  if (job_key.empty()) {
    std::random_device rd;
    job_key = "job-" + std::to_string(getpid()) + "-" + std::to_string(rd());
  }
  JobPart all{{}, "127.0.0.1", free_loopback_port()};
  for (int r = 0; r < n; ++r)
    all.ranks.push_back(r);
  return fork_job_part(n, all, body, timeout, rank_timeout, job_key);
}

LocalJob fork_job_part(int n, const JobPart& part, const RankMain& body,
                       std::chrono::seconds timeout, std::chrono::seconds rank_timeout,
                       const std::string& job_key) {
  const int port = part.port;
  std::fflush(stdout);  // or the children print the parent's buffer again
  std::fflush(stderr);
  LocalJob job;
  std::vector<pid_t> pids;
  for (const int r : part.ranks) {
    const pid_t pid = fork();
    if (pid < 0) {
      std::fprintf(stderr, "fork_local_job: fork of rank %d failed: %s\n", r, std::strerror(errno));
      job.started = false;
      for (pid_t p : pids)
        kill(p, SIGKILL);
      break;
    }
    if (pid == 0) {
      int status = 0;
      try {
        verbs::BootstrapConfig c = local_job_config(r, n, port, job_key, rank_timeout);
        c.root_host = part.root_host;
        status = body(c);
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
  job.ranks.resize(pids.size());
  std::vector<pollfd> fds;
  for (pid_t pid : pids)
    fds.push_back({static_cast<int>(syscall(SYS_pidfd_open, pid, 0)), POLLIN, 0});
  const Deadline deadline = Deadline::after(timeout);
  std::size_t left = pids.size();
  while (left > 0) {
    const int r = ::poll(fds.data(), fds.size(), deadline.poll_timeout_ms());
    if (r == 0) {  // the deadline: kill what is left, then reap it below
      job.timed_out = true;
      for (std::size_t i = 0; i < pids.size(); ++i)
        if (fds[i].fd >= 0) kill(pids[i], SIGKILL);
    }
    for (std::size_t i = 0; i < pids.size(); ++i) {
      if (fds[i].fd < 0 || (r != 0 && fds[i].revents == 0)) continue;
      int status = 0;
      if (waitpid(pids[i], &status, r == 0 ? 0 : WNOHANG) != pids[i]) continue;
      ::close(fds[i].fd);
      fds[i].fd = -1;
      --left;
      RankExit& e = job.ranks[i];
      e.rank = part.ranks[i];
      e.exited = WIFEXITED(status);
      e.exit_status = WIFEXITED(status) ? WEXITSTATUS(status) : 0;
      e.signal = WIFSIGNALED(status) ? WTERMSIG(status) : 0;
    }
  }
  return job;
}

}  // namespace tw::support
