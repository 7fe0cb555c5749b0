// The names of data-path statuses and of failed completions, for the errors
// that callers build from them.
#include <infiniband/verbs.h>

#include <cstring>
#include <string>

#include "tilewire/verbs/completion.hpp"
#include "tilewire/verbs/status.hpp"

namespace tw::verbs {

std::string_view status_name(Status s) noexcept {
  switch (s) {
    case Status::ok:
      return "ok";
    case Status::busy:
      return "queue full";
    case Status::out_of_range:
      return "offset or length outside the region";
    case Status::too_large:
      return "payload larger than the receive buffer or slot";
    case Status::no_receive:
      return "peer has no receive posted";
    case Status::bad_key:
      return "remote key not valid at the peer";
    case Status::peer_lost:
      return "peer lost";
    case Status::remote_error:
      return "remote operation error";
    case Status::timeout:
      return "deadline passed";
    case Status::flushed:
      return "flushed after an earlier failure";
    case Status::error:
      return "error";
  }
  return "unknown status";
}

namespace {
std::string_view opcode_name(Opcode op) {
  switch (op) {
    case Opcode::write:
      return "write";
    case Opcode::write_with_imm:
      return "write_with_imm";
    case Opcode::send:
      return "send";
    case Opcode::recv:
      return "receive";
    case Opcode::recv_rdma_with_imm:
      return "receive (write_with_imm)";
    case Opcode::error:
      return "connection";
    case Opcode::repost:
      return "re-posting a receive";
  }
  return "operation";
}
}  // namespace

std::string describe(const Completion& c) {
  std::string s(opcode_name(c.opcode));
  s += c.opcode == Opcode::recv || c.opcode == Opcode::recv_rdma_with_imm ? " from rank "
       : c.opcode == Opcode::repost                                       ? " for rank "
                                                                          : " to rank ";
  s += std::to_string(c.peer);
  if (c.ok()) return s + " ok";
  s += " failed: ";
  s += status_name(c.status);
  switch (c.detail_kind) {
    case DetailKind::none:
      break;
    case DetailKind::errno_value:
      s += std::string(" (") + std::strerror(c.detail) + ")";
      break;
    case DetailKind::verbs_wc_status:
      s += std::string(" (") + ibv_wc_status_str(static_cast<ibv_wc_status>(c.detail)) + ")";
      break;
    case DetailKind::verbs_async_event:
      s += std::string(" (async event ") +
           ibv_event_type_str(static_cast<ibv_event_type>(c.detail)) + ")";
      break;
  }
  return s;
}

Completion repost_failure(int peer, std::uint64_t wr_id, Status status) noexcept {
  Completion c;
  c.wr_id = wr_id;
  c.peer = peer;
  c.opcode = Opcode::repost;
  c.status = status;
  return c;
}

}  // namespace tw::verbs
