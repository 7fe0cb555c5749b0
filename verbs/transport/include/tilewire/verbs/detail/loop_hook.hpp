// How the loopback test transport ("loop": every rank a thread, faults on
// purpose) joins Device::open without shipping in the library: the test
// library that holds it (tests/loopback) sets the factory as it loads.
#pragma once

#include <memory>

#include "tilewire/verbs/device.hpp"

namespace tw::verbs::detail {

using DeviceFactory = std::unique_ptr<Device> (*)(const DeviceOptions&);
// Called once, before main, by tests/loopback; nullptr unsets.
void set_loopback_factory(DeviceFactory factory) noexcept;

}  // namespace tw::verbs::detail
