// Endpoint's convenience posts (out of line: endpoint.hpp says why) and
// the default post_write().
#include "tilewire/verbs/endpoint.hpp"

namespace tw::verbs {

Status Endpoint::post_write(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
                            std::size_t length, const RemoteBuffer& dst, std::uint64_t dst_offset,
                            bool signaled) noexcept {
  const WorkRequest wr{wr_id, WorkOp::write, &src, src_offset, length,
                       dst,   dst_offset,    0,    signaled};
  return post({&wr, 1});
}

Status Endpoint::write_with_imm(std::uint64_t wr_id, const MemoryRegion& src,
                                std::size_t src_offset, std::size_t length, const RemoteBuffer& dst,
                                std::uint64_t dst_offset, std::uint32_t imm,
                                bool signaled) noexcept {
  const WorkRequest wr{
      wr_id, WorkOp::write_with_imm, &src, src_offset, length, dst, dst_offset, imm, signaled};
  return post({&wr, 1});
}

Status Endpoint::send(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
                      std::size_t length, bool signaled) noexcept {
  const WorkRequest wr{wr_id, WorkOp::send, &src, src_offset, length, {}, 0, 0, signaled};
  return post({&wr, 1});
}

}  // namespace tw::verbs
