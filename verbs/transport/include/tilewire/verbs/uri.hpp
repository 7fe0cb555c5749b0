// Transport URIs: "ibverbs:<device>[:<port>[:<gid-index>]]", two rails as
// "ibverbs:<rail>+<rail>" (each rail a <device>[:<port>[:<gid-index>]]: a
// connection lives on one and moves to the other when its rail fails),
// "shm", "loop" (in-process, for tests: tilewire/testing/loopback.hpp), "auto".
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace tw::verbs {

enum class Transport : std::uint8_t { ibverbs, shm, loopback, automatic };

std::string_view transport_name(Transport t) noexcept;

// Most rails a device spreads its connections over.
inline constexpr std::size_t kMaxRails = 2;

struct Uri {
  Transport transport = Transport::automatic;
  std::string device;            // ibverbs device name; empty = first device
  std::uint8_t port = 1;         // ibverbs port
  std::optional<int> gid_index;  // unset: the first RoCE v2 GID (IPv4-mapped preferred)
  // ibverbs: the rails after the first (device, port and GID index each); the
  // first rail is the fields above.
  std::vector<Uri> more_rails;

  // Throws tw::Error naming the bad part of `text`.
  static Uri parse(std::string_view text);
  std::string to_string() const;
};

// The uri to open when the program gives none: TW_TRANSPORT, else "auto".
std::string default_transport_uri();

}  // namespace tw::verbs
