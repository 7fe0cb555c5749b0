// The ibverbs device: open the context, choose port and GID, allocate the
// protection domain; memory registration; the factory.
#include "backends.hpp"
#include "ibverbs_backend.hpp"

namespace tw::verbs::detail {

IbvDevice::IbvDevice(const Uri& uri, DeviceOptions opts)
    : Device(std::move(opts)), port_(uri.port) {
  int count = 0;
  errno = 0;
  DeviceList list(ibv_get_device_list(&count));
  if (!list) {
    throw Error("ibverbs: " + explain_device_list_error(errno));
  }
  ibv_device* chosen = nullptr;
  std::string names;
  for (int i = 0; i < count; ++i) {
    const char* n = ibv_get_device_name(list.get()[i]);
    names += (names.empty() ? "" : ", ") + std::string(n);
    if (chosen == nullptr && (uri.device.empty() || uri.device == n)) chosen = list.get()[i];
  }
  if (chosen == nullptr) {
    throw Error(count == 0
                    ? "ibverbs: no RDMA devices on this host (ibv_get_device_list returned none)"
                    : "ibverbs: no RDMA device named '" + uri.device + "'; devices here: " + names);
  }
  const std::string dev_name = ibv_get_device_name(chosen);
  context_.reset(ibv_open_device(chosen));
  if (!context_) throw_errno("ibv_open_device", errno, "(" + dev_name + ")");
  if (ibv_query_device(context_.get(), &device_attr_) != 0) {
    throw_errno("ibv_query_device", errno, "(" + dev_name + ")");
  }
  if (port_ < 1 || port_ > device_attr_.phys_port_cnt) {
    throw Error("ibverbs: " + dev_name + " has no port " + std::to_string(port_) + " (it has " +
                std::to_string(device_attr_.phys_port_cnt) + ")");
  }
  if (ibv_query_port(context_.get(), port_, &port_attr_) != 0) {
    throw_errno("ibv_query_port", errno, "(" + dev_name + " port " + std::to_string(port_) + ")");
  }
  if (port_attr_.state != IBV_PORT_ACTIVE) {
    throw Error("ibverbs: " + dev_name + " port " + std::to_string(port_) + " is " +
                ibv_port_state_str(port_attr_.state) + ", not ACTIVE (is its link up?)");
  }
  choose_gid(uri);
  pd_.reset(ibv_alloc_pd(context_.get()));
  if (!pd_) throw_errno("ibv_alloc_pd", errno, "on " + dev_name);
  // Async events are drained from wait(); the descriptor must not block it.
  const int fl = fcntl(context_->async_fd, F_GETFL);
  fcntl(context_->async_fd, F_SETFL, fl | O_NONBLOCK);
}

void IbvDevice::choose_gid(const Uri& uri) {
  const std::string dev_name = ibv_get_device_name(context_->device);
  if (!is_ethernet()) {  // InfiniBand: LID routing, GID 0 for completeness
    gid_index_ = uri.gid_index.value_or(0);
    ibv_query_gid(context_.get(), port_, gid_index_, &gid_);
    return;
  }
  auto roce_v2 = [&](int idx, ibv_gid_entry& e) {
    return ibv_query_gid_ex(context_.get(), port_, static_cast<std::uint32_t>(idx), &e, 0) == 0 &&
           e.gid_type == IBV_GID_TYPE_ROCE_V2;
  };
  ibv_gid_entry e{};
  if (uri.gid_index) {
    gid_index_ = *uri.gid_index;
    if (ibv_query_gid_ex(context_.get(), port_, static_cast<std::uint32_t>(gid_index_), &e, 0) !=
        0) {
      throw_errno("ibv_query_gid_ex", errno,
                  "(" + dev_name + " port " + std::to_string(port_) + " GID index " +
                      std::to_string(gid_index_) + ")");
    }
    std::memcpy(gid_.raw, e.gid.raw, sizeof(gid_.raw));
    return;
  }
  int fallback = -1;
  for (int i = 0; i < port_attr_.gid_tbl_len; ++i) {
    if (!roce_v2(i, e)) continue;
    ibv_gid g{};
    std::memcpy(g.raw, e.gid.raw, sizeof(g.raw));
    if (is_ipv4_mapped(g)) {  // IPv4-mapped: routable without IPv6 neighbour setup
      gid_index_ = i;
      gid_ = g;
      return;
    }
    if (fallback < 0) fallback = i;
  }
  if (fallback < 0) {
    throw Error(
        "ibverbs: " + dev_name + " port " + std::to_string(port_) +
        " has no RoCE v2 GID (does its netdev have an IP address?); name one with ibverbs:" +
        dev_name + ":" + std::to_string(port_) + ":<gid-index>");
  }
  gid_index_ = fallback;
  ibv_query_gid_ex(context_.get(), port_, static_cast<std::uint32_t>(fallback), &e, 0);
  std::memcpy(gid_.raw, e.gid.raw, sizeof(gid_.raw));
}

std::unique_ptr<Endpoint> IbvDevice::create_endpoint(CompletionQueue& cq, int peer,
                                                     const EndpointOptions& opts) {
  auto* icq = dynamic_cast<IbvCompletionQueue*>(&cq);
  if (icq == nullptr)
    throw Error("ibverbs create_endpoint: the completion queue is not from an ibverbs device");
  return std::make_unique<IbvEndpoint>(*this, *icq, peer, opts);
}

std::unique_ptr<Device> open_ibverbs_device(const Uri& uri, const DeviceOptions& options) {
  return std::make_unique<IbvDevice>(uri, options);
}

}  // namespace tw::verbs::detail
