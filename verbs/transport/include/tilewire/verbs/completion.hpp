// Completion: one finished work request, the same record on both backends.
#pragma once

#include <cstdint>
#include <string>

#include "tilewire/verbs/status.hpp"

namespace tw::verbs {

enum class Opcode : std::uint8_t {
  write,               // our RDMA write finished (signaled only)
  write_with_imm,      // our RDMA write with immediate finished (signaled only)
  send,                // our send finished (signaled only)
  recv,                // a send from the peer landed in a posted receive
  recv_rdma_with_imm,  // a peer's write_with_imm consumed a posted receive
  error,               // connection-level event with no work request (peer lost, QP fatal)
  // Not from the queue: a receive that could not be re-posted, reported as
  // a failed completion by the code that posts it (ChannelHub, barriers).
  repost,
};

// What Completion::detail holds.
enum class DetailKind : std::uint8_t { none, errno_value, verbs_wc_status, verbs_async_event };

struct Completion {
  std::uint64_t wr_id = 0;  // caller's id of the work request
  // Bytes received (receive side). For a write_with_imm longer than the
  // device's max_message, which is split, it counts only the last piece.
  std::uint32_t byte_len = 0;
  std::uint32_t imm = 0;   // immediate data, host order (when has_imm)
  std::int32_t peer = -1;  // rank at the other end of the endpoint
  Opcode opcode = Opcode::error;
  Status status = Status::ok;
  bool has_imm = false;
  DetailKind detail_kind = DetailKind::none;
  std::int32_t detail = 0;  // ibv_wc_status, ibv_event_type, or errno (see detail_kind)

  bool ok() const noexcept { return status == Status::ok; }
};

// "write to rank 3 failed: remote key not valid at the peer (remote access
// error)": for setup
// code turning a failed completion into a tw::Error.
std::string describe(const Completion& c);

// A receive that could not be re-posted to `peer` (its Status), as a failed
// completion: the hub's and the barriers' callers report it like any other.
Completion repost_failure(int peer, std::uint64_t wr_id, Status status) noexcept;

}  // namespace tw::verbs
