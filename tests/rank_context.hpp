// One rank's transport stack for tests: bootstrap, device, completion queue.
#pragma once

#include <cstdlib>
#include <memory>
#include <string>

#include "multiprocess.hpp"
#include "program_knobs.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::testing {

struct RankContext {
  explicit RankContext(const verbs::BootstrapConfig& c, int cq_depth = 4096)
      : boot(c),
        device(
            verbs::Device::open(test_transport(c.rank), verbs::DeviceOptions{c.rank, c.job_key})),
        cq(device->create_completion_queue(cq_depth)) {}
  verbs::Bootstrap boot;
  std::unique_ptr<verbs::Device> device;
  std::unique_ptr<verbs::CompletionQueue> cq;
};

// Scales iteration counts down where the suite runs slowly (the soft-RoCE
// guest sets TW_TEST_SCALE=0.01).
inline long scaled(long n) {
  const double s = support::program_knob_real("TW_TEST_SCALE").value_or(1.0);
  const long m = static_cast<long>(static_cast<double>(n) * (s > 0 ? s : 1.0));
  return m < 1 ? 1 : m;
}

// The two-rail tests' commands that take a rail down and up again
// (TW_TEST_RAIL_DOWN, TW_TEST_RAIL_UP; the soft-RoCE rails mode sets them):
// empty when unset.
inline std::string rail_command(std::string_view knob) {
  return support::program_knob_text(knob).value_or("");
}

// Waits for one completion or fails the test with what arrived instead.
inline verbs::Completion wait_one(verbs::CompletionQueue& cq,
                                  std::chrono::seconds timeout = std::chrono::seconds(30)) {
  verbs::Completion c;
  const int n = cq.wait({&c, 1}, Deadline::after(timeout));
  if (n != 1) throw Error("no completion within " + std::to_string(timeout.count()) + " s");
  return c;
}

}  // namespace tw::testing
