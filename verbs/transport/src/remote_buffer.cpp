// RemoteBuffer: decoding the 32 bytes a peer sends for one of its regions.
#include "tilewire/verbs/remote_buffer.hpp"

#include <cstring>
#include <string>

#include "tilewire/core/error.hpp"

namespace tw::verbs {

RemoteBuffer RemoteBuffer::from_bytes(std::span<const std::byte> in) {
  if (in.size() != sizeof(RemoteBuffer)) {
    throw Error("RemoteBuffer::from_bytes: expected " + std::to_string(sizeof(RemoteBuffer)) +
                " bytes, got " + std::to_string(in.size()));
  }
  RemoteBuffer b;
  std::memcpy(&b, in.data(), sizeof(b));
  return b;
}

}  // namespace tw::verbs
