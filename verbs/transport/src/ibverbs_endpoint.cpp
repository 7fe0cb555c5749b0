// The ibverbs endpoint: an RC queue pair through INIT, RTR and RTS, and the
// data path (one chained ibv_post_send per batch, selective signaling).
#include "backends.hpp"
#include "ibverbs_backend.hpp"

namespace tw::verbs::detail {

IbvEndpoint::IbvEndpoint(IbvDevice& dev, IbvCompletionQueue& cq, int peer,
                         const EndpointOptions& opts, std::uint8_t rail)
    : Endpoint(peer),
      dev_(dev),
      cq_(cq),
      rail_(rail),
      send_depth_(opts.send_depth),
      max_message_(dev.port_attr().max_msg_sz),
      batches_(opts.send_depth + 1),
      chain_(opts.send_depth),
      sges_(opts.send_depth) {
  ibv_qp_init_attr init{};
  init.send_cq = cq.cq();
  init.recv_cq = cq.cq();
  init.qp_type = IBV_QPT_RC;
  init.cap.max_send_wr = opts.send_depth;
  init.cap.max_recv_wr = opts.recv_depth;
  init.cap.max_send_sge = 1;
  init.cap.max_recv_sge = 1;
  for (std::uint32_t inl : {kInlineRequest, 64U, 0U}) {  // ask for less where the device refuses
    init.cap.max_inline_data = inl;
    qp_.reset(ibv_create_qp(dev.pd(), &init));
    if (qp_) break;
  }
  if (!qp_) throw_errno("ibv_create_qp", errno, where());
  max_inline_ = init.cap.max_inline_data;
  std::random_device rd;
  psn_ = rd() & 0xffffff;
  ibv_qp_attr attr{};
  attr.qp_state = IBV_QPS_INIT;
  attr.pkey_index = 0;
  attr.port_num = dev.port();
  attr.qp_access_flags = IBV_ACCESS_LOCAL_WRITE | IBV_ACCESS_REMOTE_WRITE;
  modify(attr, IBV_QP_STATE | IBV_QP_PKEY_INDEX | IBV_QP_PORT | IBV_QP_ACCESS_FLAGS, "INIT");
  cq.attach(qp_->qp_num, this);
}

void IbvEndpoint::modify(ibv_qp_attr& attr, int mask, const char* step, const char* hint) {
  const int rc = ibv_modify_qp(qp_.get(), &attr, mask);
  if (rc != 0) {
    throw Error(std::string("ibv_modify_qp(") + step + ") failed " + where() + ": " +
                std::strerror(rc) + hint);
  }
}

std::vector<std::byte> IbvEndpoint::address() const {
  IbvAddress a{};
  a.magic = kAddressMagic;
  a.qpn = qp_->qp_num;
  a.psn = psn_;
  a.lid = dev_.port_attr().lid;
  a.mtu = static_cast<std::uint8_t>(dev_.port_attr().active_mtu);
  a.is_global = dev_.is_ethernet() ? 1 : 0;
  std::memcpy(a.gid, dev_.gid().raw, sizeof(a.gid));
  a.rank = dev_.rank();
  std::vector<std::byte> out(sizeof(a));
  std::memcpy(out.data(), &a, sizeof(a));
  return out;
}

void IbvEndpoint::connect(std::span<const std::byte> peer_address) {
  IbvAddress a{};
  if (peer_address.size() != sizeof(a)) {
    throw Error("ibverbs connect " + where() + ": address of " +
                std::to_string(peer_address.size()) +
                " bytes is not an ibverbs endpoint address (is the peer on another transport?)");
  }
  std::memcpy(&a, peer_address.data(), sizeof(a));
  if (a.magic != kAddressMagic)
    throw Error("ibverbs connect " + where() + ": not an ibverbs endpoint address");
  ibv_qp_attr attr{};
  attr.qp_state = IBV_QPS_RTR;
  // The path MTU is the smaller of the two ports' active MTUs, never a constant.
  attr.path_mtu = std::min(dev_.port_attr().active_mtu, static_cast<ibv_mtu>(a.mtu));
  attr.dest_qp_num = a.qpn;
  attr.rq_psn = a.psn;
  attr.max_dest_rd_atomic = 1;
  attr.min_rnr_timer = kMinRnrTimer;
  attr.ah_attr.dlid = a.lid;
  attr.ah_attr.sl = 0;
  attr.ah_attr.src_path_bits = 0;
  attr.ah_attr.port_num = dev_.port();
  if (a.is_global != 0) {
    attr.ah_attr.is_global = 1;
    std::memcpy(attr.ah_attr.grh.dgid.raw, a.gid, sizeof(a.gid));
    attr.ah_attr.grh.sgid_index = static_cast<std::uint8_t>(dev_.gid_index());
    attr.ah_attr.grh.hop_limit = 64;
  }
  const std::string hint = dev_.is_ethernet()
                               ? " (is GID index " + std::to_string(dev_.gid_index()) +
                                     " a RoCE v2 GID reachable from the peer's GID " +
                                     [&] {
                                       ibv_gid g{};
                                       std::memcpy(g.raw, a.gid, 16);
                                       return gid_text(g);
                                     }() +
                                     "?)"
                               : "";
  modify(attr,
         IBV_QP_STATE | IBV_QP_AV | IBV_QP_PATH_MTU | IBV_QP_DEST_QPN | IBV_QP_RQ_PSN |
             IBV_QP_MAX_DEST_RD_ATOMIC | IBV_QP_MIN_RNR_TIMER,
         "RTR", hint.c_str());
  ibv_qp_attr rts{};
  rts.qp_state = IBV_QPS_RTS;
  rts.timeout = kAckTimeout;
  rts.retry_cnt = kRetryCount;
  rts.rnr_retry = kRnrRetryInfinite;
  rts.sq_psn = psn_;
  rts.max_rd_atomic = 1;
  modify(rts,
         IBV_QP_STATE | IBV_QP_TIMEOUT | IBV_QP_RETRY_CNT | IBV_QP_RNR_RETRY | IBV_QP_SQ_PSN |
             IBV_QP_MAX_QP_RD_ATOMIC,
         "RTS");
}

// One send-queue entry for bytes [done, done + len) of `wr` (`last`: its
// final piece). `since` counts the unsignaled entries before it; a run of
// half the queue is ended by a signaled one, or the queue would fill with
// entries no completion retires.
inline void IbvEndpoint::fill(ibv_send_wr& s, ibv_sge& g, const WorkRequest& wr, std::size_t done,
                              std::size_t len, bool last, std::uint32_t& since) const noexcept {
  s = ibv_send_wr{};
  s.wr_id = wr.wr_id;
  if (len > 0) {
    g.addr = reinterpret_cast<std::uint64_t>(wr.src->data() + wr.src_offset + done);
    g.length = static_cast<std::uint32_t>(len);
    g.lkey = wr.src->lkey_on(rail_);
    s.sg_list = &g;
    s.num_sge = 1;
  }
  if (wr.op == WorkOp::send) {
    s.opcode = IBV_WR_SEND;
  } else {
    s.opcode =
        last && wr.op == WorkOp::write_with_imm ? IBV_WR_RDMA_WRITE_WITH_IMM : IBV_WR_RDMA_WRITE;
    s.wr.rdma.remote_addr = wr.dst.addr + wr.dst_offset + done;
    s.wr.rdma.rkey = rail_ == 0 ? wr.dst.rkey : wr.dst.rail_rkey;
  }
  if (last && wr.op != WorkOp::write) s.imm_data = htonl(wr.imm);
  if (len > 0 && len <= max_inline_) s.send_flags |= IBV_SEND_INLINE;
  bool signaled = last && wr.signaled;
  ++since;
  if (!signaled && since >= send_depth_ / 2) {
    signaled = true;  // retire the unsignaled run before the queue fills
    s.wr_id = kInternalWrId;
  }
  if (signaled) {
    s.send_flags |= IBV_SEND_SIGNALED;
    since = 0;
  }
}

// The bookkeeping of one entry the device took.
inline void IbvEndpoint::account(const ibv_send_wr& s) noexcept {
  ++since_signaled_;
  ++outstanding_;
  if ((s.send_flags & IBV_SEND_SIGNALED) != 0) {
    batches_[signaled_tail_++ % batches_.size()] = since_signaled_;
    since_signaled_ = 0;
  }
}

// One request of one piece, the latency-critical case: built on the stack
// and posted without the batch's counting and chain (half the instructions
// before ibv_post_send; docs/PERFORMANCE.md, "The post").
inline Status IbvEndpoint::post_single(const WorkRequest& wr) noexcept {
  if (const Status st = check_bounds(wr); st != Status::ok) return st;
  if (outstanding_ >= send_depth_) return Status::busy;
  ibv_send_wr s;
  ibv_sge g;
  std::uint32_t since = since_signaled_;
  fill(s, g, wr, 0, wr.length, true, since);
  ibv_send_wr* bad = nullptr;
  const int rc = ibv_post_send(qp_.get(), &s, &bad);
  if (rc != 0) return rc == ENOMEM ? Status::busy : Status::error;
  account(s);
  return Status::ok;
}

// write()'s path: the request is built where post_single() is inline, so it
// stays in registers instead of being stored for post() to read back.
Status IbvEndpoint::post_write(std::uint64_t wr_id, const MemoryRegion& src, std::size_t src_offset,
                               std::size_t length, const RemoteBuffer& dst,
                               std::uint64_t dst_offset, bool signaled) noexcept {
  const WorkRequest wr{wr_id, WorkOp::write, &src, src_offset, length,
                       dst,   dst_offset,    0,    signaled};
  if (length <= max_message_) return post_single(wr);
  return post({&wr, 1});
}

Status IbvEndpoint::post(std::span<const WorkRequest> requests) noexcept {
  if (requests.size() == 1 && requests[0].length <= max_message_) return post_single(requests[0]);

  // Count the send-queue slots first: a batch is posted whole or not at all.
  std::uint32_t slots = 0;
  for (const WorkRequest& wr : requests) {
    if (const Status st = check_bounds(wr); st != Status::ok) return st;
    const std::size_t chunks =
        wr.length <= max_message_ ? 1 : (wr.length + max_message_ - 1) / max_message_;
    slots += static_cast<std::uint32_t>(chunks);
  }
  if (slots == 0) return Status::ok;
  if (outstanding_ + slots > send_depth_) return Status::busy;

  // Build the whole chain, deciding which requests are signaled; the
  // bookkeeping is committed only for what the device accepted.
  std::uint32_t since = since_signaled_;
  std::size_t used = 0;
  for (const WorkRequest& wr : requests) {
    std::size_t done = 0;
    do {
      const std::size_t len = std::min(wr.length - done, max_message_);
      fill(chain_[used], sges_[used], wr, done, len, done + len == wr.length, since);
      chain_[used].next = &chain_[used + 1];
      ++used;
      done += len;
    } while (done < wr.length);
  }
  chain_[used - 1].next = nullptr;
  ibv_send_wr* bad = nullptr;
  const int rc = ibv_post_send(qp_.get(), chain_.data(), &bad);
  // On failure `bad` is the first request not posted; those before it were.
  const std::size_t posted =
      rc == 0 ? used : (bad == nullptr ? 0 : static_cast<std::size_t>(bad - chain_.data()));
  for (std::size_t i = 0; i < posted; ++i)
    account(chain_[i]);
  if (rc == 0) return Status::ok;
  // Nothing taken and the queue full: the caller may retry the batch. Part
  // of it taken: a retry would repeat that part, so the batch fails.
  return posted == 0 && rc == ENOMEM ? Status::busy : Status::error;
}

Status IbvEndpoint::post_recv(std::uint64_t wr_id, const MemoryRegion* buffer, std::size_t offset,
                              std::size_t length) noexcept {
  ibv_recv_wr r{};
  ibv_sge g{};
  r.wr_id = wr_id;
  if (length > 0) {
    if (buffer == nullptr || offset > buffer->size() || length > buffer->size() - offset) {
      return Status::out_of_range;
    }
    g.addr = reinterpret_cast<std::uint64_t>(buffer->data() + offset);
    g.length = static_cast<std::uint32_t>(length);
    g.lkey = buffer->lkey_on(rail_);
    r.sg_list = &g;
    r.num_sge = 1;
  }
  ibv_recv_wr* bad = nullptr;
  const int rc = ibv_post_recv(qp_.get(), &r, &bad);
  return rc == 0 ? Status::ok : (rc == ENOMEM ? Status::busy : Status::error);
}

}  // namespace tw::verbs::detail
