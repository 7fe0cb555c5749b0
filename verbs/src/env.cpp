// env_count: strict reading of TW_* counts.
#include "tilewire/verbs/env.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <string>

#include "tilewire/verbs/error.hpp"

namespace tw::verbs {

std::uint64_t env_count(const char* name, std::uint64_t fallback, std::uint64_t lo,
                        std::uint64_t hi) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return fallback;
  char* end = nullptr;
  const unsigned long long n = std::strtoull(v, &end, 10);
  if (end == v || *end != '\0' || *v == '-' || n < lo || n > hi)
    throw Error(std::string(name) + "=" + v + ": expected a count in " + std::to_string(lo) + ".." +
                std::to_string(hi));
  return n;
}

int local_ranks() noexcept {
  for (const char* name :
       {"TW_LOCAL_SIZE", "OMPI_COMM_WORLD_LOCAL_SIZE", "SLURM_NTASKS_PER_NODE"}) {
    const char* v = std::getenv(name);
    if (v != nullptr && *v != '\0') return std::max(0, std::atoi(v));
  }
  return 0;
}

bool oversubscribed() noexcept {
  return local_ranks() > sysconf(_SC_NPROCESSORS_ONLN);
}

}  // namespace tw::verbs
