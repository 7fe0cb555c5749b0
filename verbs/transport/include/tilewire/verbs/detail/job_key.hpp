// The hash of a job key that every handshake compares (shm's, the
// bootstrap's, the rendezvous'), so that a stray connection from another
// job, or a reused port, cannot join. Internal to the verbs layers.
#pragma once

#include <cstdint>
#include <string_view>

namespace tw::verbs::detail {

// FNV-1a, 64 bits: cheap, stable across builds and machines.
std::uint64_t job_key_hash(std::string_view key) noexcept;

}  // namespace tw::verbs::detail
