// RoutingRecord: what each rank declares before a frame, exchanged through
// the tree barrier (wire format: plain, fixed-width, checked).
#pragma once

#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace tw::barrier {

// Largest record a rank may contribute to an exchange (the routing record
// fits twice).
inline constexpr std::size_t kMaxRecordBytes = 64;

struct RoutingRecord {
  std::uint16_t version = 1;  // layout version of this record
  std::uint16_t flags = 0;    // bit 0: the rank has no active pixels this frame
  std::int32_t rank = -1;     // who declares it
  std::int32_t x = 0;         // VDS position of the image's upper-left corner, pixels
  std::int32_t y = 0;
  std::uint32_t width = 0;  // image size, pixels
  std::uint32_t height = 0;
  std::int32_t layer = 0;   // stacking height: larger is nearer the viewer
  std::uint32_t frame = 0;  // frame number the record is for
};
static_assert(sizeof(RoutingRecord) == 32 && alignof(RoutingRecord) == 4);
static_assert(std::is_trivially_copyable_v<RoutingRecord>);

}  // namespace tw::barrier
