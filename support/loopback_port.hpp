// A free TCP port on 127.0.0.1, for a bootstrap root that tw-run or a test
// starts on this host.
#pragma once

namespace tw::support {

// A port that was free a moment ago (bound, read back, closed); throws
// tw::Error when no socket can be had.
int free_loopback_port();

}  // namespace tw::support
