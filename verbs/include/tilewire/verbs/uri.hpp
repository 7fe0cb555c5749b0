// Transport URIs: "ibverbs:<device>[:<port>[:<gid-index>]]", "shm", "loop"
// (in-process, for tests: tilewire/verbs/loopback.hpp), "auto".
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace tw::verbs {

enum class Transport : std::uint8_t { ibverbs, shm, loopback, automatic };

std::string_view transport_name(Transport t) noexcept;

struct Uri {
  Transport transport = Transport::automatic;
  std::string device;            // ibverbs device name; empty = first device
  std::uint8_t port = 1;         // ibverbs port
  std::optional<int> gid_index;  // unset: the first RoCE v2 GID (IPv4-mapped preferred)

  // Throws tw::Error naming the bad part of `text`.
  static Uri parse(std::string_view text);
  std::string to_string() const;
};

// The uri to open when the program gives none: TW_TRANSPORT, else "auto".
std::string default_transport_uri();

}  // namespace tw::verbs
