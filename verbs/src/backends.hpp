// Factories of the two backends (internal to the verbs layer).
#pragma once

#include <memory>

#include "tilewire/verbs/device.hpp"

namespace tw::verbs::detail {

std::unique_ptr<Device> open_shm_device(const DeviceOptions& options);
std::unique_ptr<Device> open_ibverbs_device(const Uri& uri, const DeviceOptions& options);
// ibverbs:A+B (ibverbs_rails.hpp).
std::unique_ptr<Device> open_rail_device(const Uri& uri, const DeviceOptions& options);
std::unique_ptr<Device> open_loopback_device(const DeviceOptions& options);

// FNV-1a of the job key: compared in every handshake so a stray connection
// from another job (or a reused port) cannot join.
std::uint64_t job_key_hash(std::string_view key) noexcept;

}  // namespace tw::verbs::detail
