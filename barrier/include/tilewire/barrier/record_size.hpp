// The largest record a rank may contribute to a barrier's exchange. The
// barrier moves records as bytes; what they mean (routing/) is not its
// business, only how large they may be.
#pragma once

#include <cstddef>

namespace tw::barrier {

// 64 bytes: a routing record (32) fits twice, and a table of 4096 ranks is
// 256 KiB, which the down phase streams in segments.
inline constexpr std::size_t kMaxRecordBytes = 64;

}  // namespace tw::barrier
