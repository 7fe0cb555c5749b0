// Factories of the two backends (internal to the verbs layer).
#pragma once

#include <memory>

#include "tilewire/verbs/detail/job_key.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::verbs::detail {

std::unique_ptr<Device> open_shm_device(const DeviceOptions& options);
std::unique_ptr<Device> open_ibverbs_device(const Uri& uri, const DeviceOptions& options);
// ibverbs:A+B (ibverbs_rails.hpp).
std::unique_ptr<Device> open_rail_device(const Uri& uri, const DeviceOptions& options);

}  // namespace tw::verbs::detail
