// The bootstrap root's address when TW_ROOT is not set: from the launcher
// that started the job (bootstrap.cpp's BootstrapConfig::from_environment).
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <string>

namespace tw::verbs::detail {

struct LauncherRoot {
  std::string host;
  std::uint16_t port = 0;
  std::string job_key;  // the same on every rank of the job, different between jobs
  std::string via;      // "PMIx" or "Slurm": for messages
};

// PMIx first (rank 0 publishes a free port on its address, every rank
// reads it after a fence, within `timeout`), where tilewire was built with
// PMIx and a PMIx server started this process; then Slurm's step
// variables. nullopt: no launcher this knows. Throws tw::Error naming the
// launcher and the step that failed.
std::optional<LauncherRoot> launcher_root(int rank, std::chrono::milliseconds timeout);

}  // namespace tw::verbs::detail
