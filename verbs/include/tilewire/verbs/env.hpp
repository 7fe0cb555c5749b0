// Tunables from the environment: one strict parser, so every TW_* count is
// read the same way and a bad value is refused with its name.
#pragma once

#include <cstdint>

namespace tw::verbs {

// The decimal value of environment variable `name` in [lo, hi], or
// `fallback` when it is unset or empty; throws tw::Error naming the variable
// and the range otherwise.
std::uint64_t env_count(const char* name, std::uint64_t fallback, std::uint64_t lo,
                        std::uint64_t hi);

// Ranks of this job on this host, from the launcher (TW_LOCAL_SIZE from
// tw-run, OMPI_COMM_WORLD_LOCAL_SIZE, SLURM_NTASKS_PER_NODE); 0 if unknown.
int local_ranks() noexcept;
// More ranks on this host than CPUs: a waiter that spins delays the peer it
// waits for, and every extra hop costs a scheduler hand-off.
bool oversubscribed() noexcept;

}  // namespace tw::verbs
