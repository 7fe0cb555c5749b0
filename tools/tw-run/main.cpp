// tw-run: starts N ranks of a program on this host, with the bootstrap
// environment set (TW_RANK, TW_SIZE, TW_ROOT, TW_JOB_KEY), each bound to a
// core, each output line prefixed with its rank. When a rank fails, the
// others are stopped and tw-run exits non-zero naming the rank and why.
#include <fcntl.h>
#include <fmt/core.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <unistd.h>
#include <CLI/CLI.hpp>

#include <array>
#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <string>
#include <vector>

#include "cli.hpp"
#include "loopback_port.hpp"
#include "tilewire/core/clock.hpp"
#include "tilewire/core/knobs.hpp"
#include "topology.hpp"

namespace {

volatile std::sig_atomic_t g_stop_signal = 0;
void on_signal(int sig) {
  g_stop_signal = sig;
}

std::string job_key() {
  std::array<unsigned char, 12> b{};
  const int fd = ::open("/dev/urandom", O_RDONLY | O_CLOEXEC);
  if (fd < 0 || ::read(fd, b.data(), b.size()) != static_cast<ssize_t>(b.size())) {
    std::perror("tw-run: /dev/urandom");
    std::exit(2);
  }
  ::close(fd);
  std::string s;
  for (unsigned char c : b)
    s += fmt::format("{:02x}", c);
  return s;
}

struct Rank {
  int index = 0;
  pid_t pid = -1;
  int pidfd = -1;
  int out = -1;  // read ends
  int err = -1;
  std::string out_buf, err_buf;
  bool exited = false;
  int status = 0;
  std::string binding;
};

void emit(int fd, int rank, std::string& buf, bool flush_all) {
  std::size_t start = 0;
  for (;;) {
    const auto nl = buf.find('\n', start);
    if (nl == std::string::npos) break;
    const std::string line =
        fmt::format("[{}] {}\n", rank, std::string_view(buf).substr(start, nl - start));
    [[maybe_unused]] auto n = ::write(fd, line.data(), line.size());
    start = nl + 1;
  }
  buf.erase(0, start);
  if (flush_all && !buf.empty()) {
    const std::string line = fmt::format("[{}] {}\n", rank, buf);
    [[maybe_unused]] auto n = ::write(fd, line.data(), line.size());
    buf.clear();
  }
}

// Reads what is there; returns false at end of file.
bool pump(int& fd, int out_fd, int rank, std::string& buf) {
  char tmp[65536];
  const ssize_t n = ::read(fd, tmp, sizeof(tmp));
  if (n > 0) {
    buf.append(tmp, static_cast<std::size_t>(n));
    emit(out_fd, rank, buf, false);
    return true;
  }
  if (n < 0 && (errno == EINTR || errno == EAGAIN)) return true;
  emit(out_fd, rank, buf, true);
  ::close(fd);
  fd = -1;
  return false;
}

std::string describe_status(int status) {
  if (WIFEXITED(status)) return fmt::format("exited with status {}", WEXITSTATUS(status));
  if (WIFSIGNALED(status)) {
    return fmt::format("was killed by signal {} ({})", WTERMSIG(status),
                       strsignal(WTERMSIG(status)));
  }
  return "stopped";
}

}  // namespace

// Only building the option table can throw outside main's handlers
// (std::bad_alloc), and terminating is then the right end.
// NOLINTNEXTLINE(bugprone-exception-escape)
int main(int argc, char** argv) {
  CLI::App app{"tw-run: start N tilewire ranks on this host"};
  int n = 1;
  std::string bind = "core";
  double timeout_s = 0;
  std::vector<std::string> command;
  app.add_option("-n,--np", n, "number of ranks")->check(tw::support::cli::Range(1, 4096));
  app.add_option("--bind", bind, "core: bind rank r to core r % cores; none: no binding")
      ->check(CLI::IsMember({"core", "none"}));
  app.add_option("--timeout", timeout_s, "kill the job after this many seconds (0: never)");
  // Everything from the program name on belongs to the program.
  app.prefix_command(true);
  app.footer("usage: tw-run -n N [--bind core|none] [--timeout S] program [args...]");
  tw::support::cli::harden(app, "tw-run");
  CLI11_PARSE(app, argc, argv);
  command = app.remaining();
  if (command.empty()) {
    fmt::print(stderr, "tw-run: no program given\n{}", app.help());
    return 2;
  }

  const int port = tw::support::free_loopback_port();
  const std::string key = job_key();
  const auto topo = tw::support::topology_summary();
  std::vector<Rank> ranks(static_cast<std::size_t>(n));

  tw::core::warn_unknown_knobs_once();  // the ranks inherit the environment
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGPIPE, SIG_IGN);

  std::string bind_line;
  for (int r = 0; r < n; ++r) {
    Rank& rk = ranks[static_cast<std::size_t>(r)];
    rk.index = r;
    int out[2], err[2];
    if (pipe2(out, O_CLOEXEC) != 0 || pipe2(err, O_CLOEXEC) != 0) {
      std::perror("tw-run: pipe");
      return 2;
    }
    const pid_t pid = fork();
    if (pid < 0) {
      std::perror("tw-run: fork");
      return 2;
    }
    if (pid == 0) {
      // Each rank leads a process group of its own, so stopping it stops
      // what it started too (a shell's children would otherwise outlive it
      // and hold its output open).
      setpgid(0, 0);
      dup2(out[1], STDOUT_FILENO);
      dup2(err[1], STDERR_FILENO);
      setenv("TW_RANK", std::to_string(r).c_str(), 1);
      setenv("TW_SIZE", std::to_string(n).c_str(), 1);
      setenv("TW_LOCAL_RANK", std::to_string(r).c_str(), 1);
      setenv("TW_LOCAL_SIZE", std::to_string(n).c_str(), 1);
      setenv("TW_ROOT", fmt::format("127.0.0.1:{}", port).c_str(), 1);
      setenv("TW_JOB_KEY", key.c_str(), 1);
      // Ranks that outnumber cores must not busy-wait each other out.
      if (n > topo.pus) setenv("OMPI_MCA_mpi_yield_when_idle", "1", 0);
      if (bind == "core") {
        try {
          setenv("TW_BINDING", tw::support::bind_to_core(r).c_str(), 1);
        } catch (const std::exception& e) {
          std::fprintf(stderr, "tw-run: rank %d: %s\n", r, e.what());
          _exit(126);
        }
      } else {
        setenv("TW_BINDING", "none", 1);
      }
      std::vector<char*> args;
      args.reserve(command.size() + 1);
      for (auto& a : command)
        args.push_back(a.data());
      args.push_back(nullptr);
      execvp(args[0], args.data());
      std::fprintf(stderr, "tw-run: cannot start '%s': %s\n", args[0], std::strerror(errno));
      _exit(127);
    }
    setpgid(pid, pid);  // also here: the child may not have run yet when we signal
    ::close(out[1]);
    ::close(err[1]);
    rk.pid = pid;
    rk.out = out[0];
    rk.err = err[0];
    rk.pidfd = static_cast<int>(syscall(SYS_pidfd_open, pid, 0));
    if (rk.pidfd < 0) {
      std::perror("tw-run: pidfd_open");
      return 2;
    }
    if (bind == "core") {
      const int core = r % std::max(topo.cores, 1);
      bind_line += fmt::format("{}{}->core {}", r == 0 ? "" : ", ", r, core);
    }
  }
  fmt::print(stderr, "tw-run: {} rank{} of '{}', root 127.0.0.1:{}, binding: {}{}\n", n,
             n == 1 ? "" : "s", command[0], port, bind == "core" ? bind_line : "none",
             n > topo.pus ? fmt::format(" (oversubscribed: {} PUs)", topo.pus) : "");

  const std::int64_t deadline =
      timeout_s > 0 ? tw::now_ns() + static_cast<std::int64_t>(timeout_s * 1e9) : INT64_MAX;
  int running = n;
  int failed_rank = -1;
  int failed_status = 0;
  std::int64_t kill_at = INT64_MAX;  // SIGKILL stragglers after a grace period
  bool stopping = false;
  // Every rank's whole process group, also of a rank that has exited: what
  // it left running is still the job's (ESRCH once the group is gone).
  auto stop_all = [&](int sig) {
    for (auto& rk : ranks)
      ::kill(-rk.pid, sig);
  };
  while (running > 0 || std::any_of(ranks.begin(), ranks.end(),
                                    [](const Rank& r) { return r.out >= 0 || r.err >= 0; })) {
    std::vector<pollfd> fds;
    std::vector<std::pair<Rank*, int>> what;  // 0 out, 1 err, 2 exit
    for (auto& rk : ranks) {
      if (rk.out >= 0) {
        fds.push_back({rk.out, POLLIN, 0});
        what.emplace_back(&rk, 0);
      }
      if (rk.err >= 0) {
        fds.push_back({rk.err, POLLIN, 0});
        what.emplace_back(&rk, 1);
      }
      if (!rk.exited) {
        fds.push_back({rk.pidfd, POLLIN, 0});
        what.emplace_back(&rk, 2);
      }
    }
    const int r = ::poll(fds.data(), fds.size(), 100);
    if (g_stop_signal != 0 && !stopping) {
      fmt::print(stderr, "tw-run: got signal {}, stopping all ranks\n",
                 static_cast<int>(g_stop_signal));
      stopping = true;
      stop_all(SIGTERM);
      kill_at = tw::now_ns() + 2'000'000'000;
      if (failed_rank < 0) {
        failed_rank = -2;
        failed_status = 128 + g_stop_signal;
      }
    }
    if (!stopping && tw::now_ns() > deadline) {
      fmt::print(stderr, "tw-run: timeout of {} s passed, stopping all ranks\n", timeout_s);
      stopping = true;
      stop_all(SIGTERM);
      kill_at = tw::now_ns() + 2'000'000'000;
      if (failed_rank < 0) {
        failed_rank = -3;
        failed_status = 124;
      }
    }
    if (tw::now_ns() > kill_at) stop_all(SIGKILL);
    if (r <= 0) continue;
    for (std::size_t i = 0; i < fds.size(); ++i) {
      if (fds[i].revents == 0) continue;
      Rank& rk = *what[i].first;
      if (what[i].second == 0) pump(rk.out, STDOUT_FILENO, rk.index, rk.out_buf);
      if (what[i].second == 1) pump(rk.err, STDERR_FILENO, rk.index, rk.err_buf);
      if (what[i].second == 2) {
        if (waitpid(rk.pid, &rk.status, WNOHANG) != rk.pid) continue;
        rk.exited = true;
        ::close(rk.pidfd);
        --running;
        const bool ok = WIFEXITED(rk.status) && WEXITSTATUS(rk.status) == 0;
        if (!ok && failed_rank < 0 && !stopping) {
          failed_rank = rk.index;
          failed_status = rk.status;
          fmt::print(stderr, "tw-run: rank {} {}; stopping the other ranks\n", rk.index,
                     describe_status(rk.status));
          stopping = true;
          stop_all(SIGTERM);
          kill_at = tw::now_ns() + 2'000'000'000;
        }
      }
    }
  }
  if (failed_rank >= 0) {
    fmt::print(stderr, "tw-run: failed: rank {} {}\n", failed_rank, describe_status(failed_status));
    if (WIFEXITED(failed_status)) return WEXITSTATUS(failed_status);
    return 128 + WTERMSIG(failed_status);
  }
  if (failed_rank < -1) return failed_status;
  return 0;
}
