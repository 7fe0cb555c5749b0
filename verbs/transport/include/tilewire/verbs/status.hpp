// Status: the result of a transport data-path call (returned, never thrown);
// setup paths throw tw::Error (tilewire/core/error.hpp) instead.
#pragma once

#include <cstdint>
#include <string_view>

#include "tilewire/core/error.hpp"

namespace tw::verbs {

// Result of a data-path call. Never thrown; the caller turns a bad status into
// a tw::Error at the first place that knows the peer and the operation.
// [[nodiscard]]: a Status dropped is a failure nobody hears of. (clang-format
// 14 reads the attribute as the start of an initializer list.)
// clang-format off
enum class [[nodiscard]] Status : std::uint8_t {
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
// clang-format on

std::string_view status_name(Status s) noexcept;

}  // namespace tw::verbs
