// probe_ibverbs: the ibv_devinfo view of this host, or why there is none.
#include <arpa/inet.h>
#include <infiniband/verbs.h>
#include <sys/stat.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "ibverbs_handles.hpp"
#include "tilewire/verbs/probe.hpp"

namespace tw::verbs {

std::string explain_device_list_error(int err) {
  std::string s = "ibv_get_device_list failed: " + std::string(std::strerror(err)) +
                  (err == ENOSYS ? " (ENOSYS)" : "");
  struct stat st {};
  const bool has_sysfs = stat("/sys/class/infiniband_verbs", &st) == 0;
  if (err == ENOSYS || !has_sysfs) {
    s += ". This kernel has no RDMA support (no uverbs: /sys/class/infiniband_verbs is missing), "
         "so rdma-core cannot open any device here. Use the shm transport on this host, or run "
         "the ibverbs tests in the soft-RoCE guest (tools/softroce-vm).";
  } else if (err == EPERM || err == EACCES) {
    s += ". The uverbs devices exist but cannot be opened: check the permissions of "
         "/dev/infiniband.";
  }
  return s;
}

namespace {
std::string port_state(ibv_port_state s) {
  return ibv_port_state_str(s);
}
}  // namespace

IbverbsProbe probe_ibverbs() {
  IbverbsProbe out;
  int count = 0;
  errno = 0;
  detail::DeviceList list(ibv_get_device_list(&count));
  if (!list) {
    out.error = errno;
    out.reason = explain_device_list_error(out.error);
    return out;
  }
  if (count == 0) {
    out.reason =
        "rdma-core found no RDMA devices (the kernel has uverbs, but no device is bound; "
        "for soft-RoCE: rdma link add rxe0 type rxe netdev <if>)";
    return out;
  }
  for (int i = 0; i < count; ++i) {
    ibv_device* dev = list.get()[i];
    RdmaDeviceInfo info;
    info.name = ibv_get_device_name(dev);
    char guid[32];
    std::snprintf(guid, sizeof(guid), "%016llx",
                  static_cast<unsigned long long>(be64toh(ibv_get_device_guid(dev))));
    info.node_guid = guid;
    detail::ContextHandle ctx(ibv_open_device(dev));
    if (!ctx) {
      out.reason += info.name + ": ibv_open_device failed: " + std::strerror(errno) + "; ";
      continue;
    }
    ibv_device_attr attr{};
    if (ibv_query_device(ctx.get(), &attr) != 0) continue;
    info.max_mr_size = attr.max_mr_size;
    info.max_qp = attr.max_qp;
    for (int port = 1; port <= attr.phys_port_cnt; ++port) {
      ibv_port_attr pa{};
      if (ibv_query_port(ctx.get(), static_cast<std::uint8_t>(port), &pa) != 0) continue;
      PortInfo p;
      p.port = port;
      p.state = port_state(pa.state);
      p.active = pa.state == IBV_PORT_ACTIVE;
      p.active_mtu = 128U << pa.active_mtu;
      p.link_layer = pa.link_layer == IBV_LINK_LAYER_ETHERNET ? "Ethernet" : "InfiniBand";
      p.lid = pa.lid;
      // The GID table can hold 1024 entries; past the first empty run there is nothing.
      for (int g = 0; g < pa.gid_tbl_len && g < 64; ++g) {
        ibv_gid_entry e{};
        if (ibv_query_gid_ex(ctx.get(), static_cast<std::uint32_t>(port),
                             static_cast<std::uint32_t>(g), &e, 0) != 0) {
          continue;
        }
        const bool v2 = e.gid_type == IBV_GID_TYPE_ROCE_V2;
        if (pa.link_layer == IBV_LINK_LAYER_ETHERNET && !v2) continue;
        char buf[INET6_ADDRSTRLEN] = {};
        inet_ntop(AF_INET6, e.gid.raw, buf, sizeof(buf));
        p.gids.push_back(
            GidEntry{g, buf, v2 ? "RoCE v2" : (e.gid_type == IBV_GID_TYPE_IB ? "IB" : "RoCE v1")});
      }
      info.ports.push_back(std::move(p));
    }
    out.devices.push_back(std::move(info));
  }
  out.available = !out.devices.empty();
  if (!out.available && out.reason.empty()) out.reason = "no RDMA device could be opened";
  return out;
}

}  // namespace tw::verbs

namespace tw::verbs {
std::vector<std::string> transports_built() {
  return {"ibverbs", "shm", "loop"};
}
}  // namespace tw::verbs
