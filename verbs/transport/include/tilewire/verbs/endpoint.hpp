// Endpoint: one reliable connection to one peer rank (an RC queue pair on ibverbs).
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

#include "tilewire/verbs/memory_region.hpp"
#include "tilewire/verbs/remote_buffer.hpp"
#include "tilewire/verbs/status.hpp"

namespace tw::verbs {

enum class WorkOp : std::uint8_t { write, write_with_imm, send };

// One work request. The source is a range of a local MemoryRegion; the target
// (writes only) a range of the peer's RemoteBuffer.
struct WorkRequest {
  std::uint64_t wr_id = 0;
  WorkOp op = WorkOp::write;
  const MemoryRegion* src = nullptr;  // may be null when length == 0
  std::size_t src_offset = 0;
  std::size_t length = 0;
  RemoteBuffer dst{};  // writes: the peer's region
  std::uint64_t dst_offset = 0;
  std::uint32_t imm = 0;  // write_with_imm: delivered to the peer's receive completion
  bool signaled = true;   // false: no completion on our side unless it fails
};

class Endpoint {
 public:
  virtual ~Endpoint() = default;
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;

  int peer() const noexcept { return peer_; }

  // Setup: our address for the peer (through the bootstrap), then connect to
  // the peer's. Both throw tw::Error naming the peer on failure.
  virtual std::vector<std::byte> address() const = 0;
  virtual void connect(std::span<const std::byte> peer_address) = 0;

  // Data path: checks ranges locally (Status::out_of_range, nothing posted),
  // posts every request in one call, never allocates or throws. A batch is
  // posted whole or not at all: busy means nothing was taken (retry it);
  // error after a partial post means the connection is no longer usable.
  virtual Status post(std::span<const WorkRequest> requests) noexcept = 0;
  // A receive for the peer's next send or write_with_imm. `buffer` may be
  // null (length 0) for write_with_imm, which carries no receive payload.
  virtual Status post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                           std::size_t length) noexcept = 0;

  // Setup, optional: makes the first writes into `dst` (a peer's ring or
  // word this endpoint will write) cost what later ones do. shm maps the
  // peer's pages into this process now instead of on the first frames' page
  // faults; RDMA needs nothing (the peer's registration pinned them).
  virtual void prepare_writes(const RemoteBuffer& dst) noexcept { (void)dst; }

  // The rail this connection's requests go on: on a two-rail device
  // (ibverbs:A+B) 0 or 1, and it changes when the connection moves off a
  // failed rail; 0 on every other device.
  virtual int rail() const noexcept { return 0; }

  // Convenience forms of post(). write(), the latency-critical post, goes to
  // post_write(), which a backend overrides to skip building a WorkRequest
  // for post() (instructions a post from tw-pingpong's loop: shm 137 -> 83,
  // rxe 428 -> 403; docs/PERFORMANCE.md, "The post"). write_with_imm() and
  // send() build the request out of line.
  Status write(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
               std::size_t length, const RemoteBuffer& dst, std::uint64_t dst_offset,
               bool signaled = true) noexcept {
    return post_write(wr_id, src, src_offset, length, dst, dst_offset, signaled);
  }
  Status write_with_imm(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
                        std::size_t length, const RemoteBuffer& dst, std::uint64_t dst_offset,
                        std::uint32_t imm, bool signaled = true) noexcept;
  Status send(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
              std::size_t length, bool signaled = true) noexcept;

 protected:
  explicit Endpoint(int peer) noexcept : peer_(peer) {}

  // write(): what post() does with one WorkOp::write request, the default
  // building that request. Each override builds it in place from the
  // arguments: through a helper returning the request, GCC 12 copies `dst`
  // to the stack (shm 83 -> 87 instructions a post).
  virtual Status post_write(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
                            std::size_t length, const RemoteBuffer& dst, std::uint64_t dst_offset,
                            bool signaled) noexcept;

  // Shared range check of post(): local and remote bounds. Inline: it runs
  // on every post, before the bytes go out.
  static Status check_bounds(const WorkRequest& wr) noexcept {
    if (wr.length > 0 && (wr.src == nullptr || wr.src_offset > wr.src->size() ||
                          wr.length > wr.src->size() - wr.src_offset)) {
      return Status::out_of_range;
    }
    if (wr.op != WorkOp::send &&
        (wr.dst_offset > wr.dst.length || wr.length > wr.dst.length - wr.dst_offset)) {
      return Status::out_of_range;
    }
    return Status::ok;
  }

 private:
  int peer_;
};

}  // namespace tw::verbs
