// RoutingRecord: what each rank declares before a frame (where its image lies
// on the VDS, its layer, and how it composites), exchanged through the
// barrier. Wire format: plain, fixed-width, checked; the flag encoding lives
// here, beside the fields it packs.
#pragma once

#include <cstdint>
#include <string>
#include <type_traits>

#include "tilewire/compositor/pixel.hpp"
#include "tilewire/routing/layout.hpp"

namespace tw::routing {

inline constexpr std::uint16_t kRecordVersion = 1;

struct RoutingRecord {
  std::uint16_t version = kRecordVersion;  // layout version of this record
  // bit 0: no active pixels this frame; bits 1-7: which of the rank's
  // images; bits 8-11: pixel format; bits 12-15: operator (so a rank
  // configured differently is named before any pixel moves). See
  // record_flags().
  std::uint16_t flags = 0;
  std::int32_t rank = -1;  // who declares it
  std::int32_t x = 0;      // VDS position of the image's upper-left corner, pixels
  std::int32_t y = 0;
  std::uint32_t width = 0;  // image size, pixels
  std::uint32_t height = 0;
  std::int32_t layer = 0;   // stacking height: larger is nearer the viewer
  std::uint32_t frame = 0;  // frame number the record is for
};
static_assert(sizeof(RoutingRecord) == 32 && alignof(RoutingRecord) == 4);
static_assert(std::is_trivially_copyable_v<RoutingRecord>);

inline constexpr std::uint16_t kRecordNoPixels = 1U << 0;
// The operator bits of a pipeline that composites with a user-defined
// operator. The operator itself (name, formats, properties) is too long for
// the record and never changes during a pipeline's life: the ranks compare
// it once, when the pipeline is built (pipeline.cpp, agree_on_operator).
inline constexpr auto kUserOperator = static_cast<compositor::Operator>(0xF);

constexpr std::uint16_t record_flags(compositor::PixelFormat f, compositor::Operator op,
                                     bool no_pixels, std::int32_t image = 0) noexcept {
  return static_cast<std::uint16_t>(
      (no_pixels ? kRecordNoPixels : 0) | ((static_cast<unsigned>(image) & 0x7FU) << 1) |
      (static_cast<unsigned>(f) << 8) | (static_cast<unsigned>(op) << 12));
}
constexpr std::int32_t record_image(const RoutingRecord& r) noexcept {
  return static_cast<std::int32_t>((r.flags >> 1) & 0x7FU);
}
constexpr compositor::PixelFormat record_format(const RoutingRecord& r) noexcept {
  return static_cast<compositor::PixelFormat>((r.flags >> 8) & 0xF);
}
constexpr compositor::Operator record_operator(const RoutingRecord& r) noexcept {
  return static_cast<compositor::Operator>((r.flags >> 12) & 0xF);
}
constexpr bool record_has_pixels(const RoutingRecord& r) noexcept {
  return (r.flags & kRecordNoPixels) == 0;
}

// This rank's record of image `image` for a frame: `declared` is the active
// bounding box (or the whole image; empty when the rank has nothing to show
// there).
RoutingRecord make_record(std::int32_t rank, std::uint32_t frame, const Rect& declared,
                          std::int32_t layer, compositor::PixelFormat format,
                          compositor::Operator op, std::int32_t image = 0) noexcept;

// Checks rank r's record of image `image` against what this rank expects
// (version, rank and image, format and operator, frame); returns "" or the
// reason, naming rank r.
std::string check_record(const RoutingRecord& rec, std::int32_t r, std::uint32_t frame,
                         compositor::PixelFormat format, compositor::Operator op,
                         std::int32_t image = 0);

// The source a record declares (only for records with pixels).
inline Source source_of(const RoutingRecord& rec) noexcept {
  return Source{rec.rank,
                Rect{rec.x, rec.y, static_cast<std::int32_t>(rec.width),
                     static_cast<std::int32_t>(rec.height)},
                rec.layer, record_image(rec)};
}

}  // namespace tw::routing
