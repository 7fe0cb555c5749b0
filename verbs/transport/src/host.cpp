// local_ranks and oversubscribed: the launcher's view of this host.
#include "tilewire/verbs/host.hpp"

#include <unistd.h>

#include <charconv>
#include <cstdlib>
#include <cstring>

#include "tilewire/core/knobs.hpp"

namespace tw::verbs {

int local_ranks() {
  if (const auto n = core::knob_count("TW_LOCAL_SIZE")) return static_cast<int>(*n);
  // Other launchers' variables: theirs to get right; a value that does not
  // parse counts as unknown rather than failing a job tilewire did not start.
  for (const char* name : {"OMPI_COMM_WORLD_LOCAL_SIZE", "SLURM_NTASKS_PER_NODE"}) {
    const char* v = std::getenv(name);
    if (v == nullptr || *v == '\0') continue;
    int n = 0;
    const char* end = v + std::strlen(v);
    auto [p, ec] = std::from_chars(v, end, n);
    return ec == std::errc{} && p == end && n > 0 ? n : 0;
  }
  return 0;
}

bool oversubscribed() {
  return local_ranks() > sysconf(_SC_NPROCESSORS_ONLN);
}

}  // namespace tw::verbs
