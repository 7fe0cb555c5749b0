// libFuzzer target: the receive path's packet check (pipeline/src/
// packet_check.hpp), fed what a buggy or hostile peer could write into a
// ring slot's payload. The first bytes choose the frame (fuzz_frame.hpp);
// the rest is the packet. Whatever the check accepts must pass the oracle.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <string>

#include "fuzz_frame.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace tw::pipeline;
  tw::fuzz::Reader in{data, size};
  FrameWork w;
  Layout l;
  tw::fuzz::read_frame(in, w, l);
  const std::span<const std::byte> payload(reinterpret_cast<const std::byte*>(in.p), in.n);

  PacketView v;
  const std::string refused = check_packet(w, payload, v);
  // TW_FUZZ_VERBOSE=1: say what became of each input (to check the seeds).
  static const bool verbose = std::getenv("TW_FUZZ_VERBOSE") != nullptr;
  if (verbose)
    std::fprintf(stderr, "fuzz_packet: %s\n", refused.empty() ? "accepted" : refused.c_str());
  if (refused.empty()) tw::fuzz::check_accepted(w, l, payload, v);
  return 0;
}
