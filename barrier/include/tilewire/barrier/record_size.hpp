// The largest record a rank may contribute to a barrier's exchange. The
// barrier moves records as bytes; what they mean (routing/) is not its
// business, only how large they may be.
#pragma once

#include <cstddef>

namespace tw::barrier {

// 4 KiB: a rank with 128 images sends 128 routing records of 32 bytes. The
// table is what N ranks send (4096 ranks of one image: 128 KiB), which the
// down phase streams in segments.
inline constexpr std::size_t kMaxRecordBytes = 4096;

}  // namespace tw::barrier
