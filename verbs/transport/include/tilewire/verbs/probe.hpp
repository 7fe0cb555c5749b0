// What rdma-core sees on this host, for tw-info and for `auto`: devices,
// ports, GIDs, or the plain reason there are none.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace tw::verbs {

struct GidEntry {
  int index = 0;
  std::string gid;   // "::ffff:192.0.2.1" style text
  std::string type;  // "RoCE v2", "RoCE v1", "IB"
};

struct PortInfo {
  int port = 1;
  std::string state;             // rdma-core's text: "active", "down", ...
  bool active = false;           // state is IBV_PORT_ACTIVE
  std::uint32_t active_mtu = 0;  // bytes
  std::string link_layer;        // "Ethernet" or "InfiniBand"
  std::uint16_t lid = 0;
  std::vector<GidEntry> gids;  // RoCE v2 entries (all entries on InfiniBand)
};

struct RdmaDeviceInfo {
  std::string name;
  std::string node_guid;
  std::uint64_t max_mr_size = 0;
  int max_qp = 0;
  std::vector<PortInfo> ports;
};

struct IbverbsProbe {
  bool available = false;  // at least one device could be opened
  std::string reason;      // why none, in plain words (when !available)
  int error = 0;           // errno of the failing call
  std::vector<RdmaDeviceInfo> devices;
};

IbverbsProbe probe_ibverbs();

// Plain-words explanation of ibv_get_device_list failing with `err`.
std::string explain_device_list_error(int err);

}  // namespace tw::verbs

namespace tw::verbs {
// Transports compiled into this build, in the order `auto` tries them.
std::vector<std::string> transports_built();
}  // namespace tw::verbs
