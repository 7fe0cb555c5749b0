// RAII handles of rdma-core objects: one verbs object, one owner. Members of
// the classes holding them are declared in the verbs hierarchy's order
// (context, then PD, then CQ/MR/QP) so they are destroyed in reverse.
#pragma once

#include <infiniband/verbs.h>

#include <memory>

namespace tw::verbs::detail {

struct DeviceListDeleter {
  void operator()(ibv_device** l) const noexcept { ibv_free_device_list(l); }
};
struct ContextDeleter {
  void operator()(ibv_context* c) const noexcept { ibv_close_device(c); }
};
struct PdDeleter {
  void operator()(ibv_pd* p) const noexcept { ibv_dealloc_pd(p); }
};
struct MrDeleter {
  void operator()(ibv_mr* m) const noexcept { ibv_dereg_mr(m); }
};
struct CompChannelDeleter {
  void operator()(ibv_comp_channel* c) const noexcept { ibv_destroy_comp_channel(c); }
};
struct CqDeleter {
  void operator()(ibv_cq* c) const noexcept { ibv_destroy_cq(c); }
};
struct QpDeleter {
  void operator()(ibv_qp* q) const noexcept { ibv_destroy_qp(q); }
};

using DeviceList = std::unique_ptr<ibv_device*, DeviceListDeleter>;
using ContextHandle = std::unique_ptr<ibv_context, ContextDeleter>;
using PdHandle = std::unique_ptr<ibv_pd, PdDeleter>;
using MrHandle = std::unique_ptr<ibv_mr, MrDeleter>;
using CompChannelHandle = std::unique_ptr<ibv_comp_channel, CompChannelDeleter>;
using CqHandle = std::unique_ptr<ibv_cq, CqDeleter>;
using QpHandle = std::unique_ptr<ibv_qp, QpDeleter>;

}  // namespace tw::verbs::detail
