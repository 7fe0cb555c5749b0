// Errors of the transport: tw::Error for setup paths (throws), Status for data paths (returned).
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>
#include <string_view>

namespace tw {

// Thrown by setup calls. The message names the failed call, the errno or
// verbs status text, the device and the peer rank where those are known.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// "<call> failed: <strerror(err)>" (the errno-taking setup helper).
[[noreturn]] void throw_errno(std::string_view call, int err, std::string_view context = {});

}  // namespace tw

namespace tw::verbs {

// Result of a data-path call. Never thrown; the caller turns a bad status into
// a tw::Error at the first place that knows the peer and the operation.
enum class Status : std::uint8_t {
  ok = 0,
  busy,          // send queue or completion ring full: progress, then retry
  out_of_range,  // offset/length outside the local or remote region (refused before posting)
  too_large,     // payload larger than the receive buffer or slot
  no_receive,    // the peer has no receive posted (shm; verbs retries in hardware)
  bad_key,       // remote key unknown to the peer (shm), or remote access error (verbs)
  peer_lost,     // the peer process died or its connection broke
  remote_error,  // the peer's side failed the operation
  timeout,       // a deadline passed
  flushed,       // the work request was flushed because the connection failed earlier
  error,         // any other failure (the completion's detail says which)
};

std::string_view status_name(Status s) noexcept;

}  // namespace tw::verbs
