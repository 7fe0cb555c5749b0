// Building and checking routing records.
#include "tilewire/routing/routing_record.hpp"

namespace tw::routing {

using compositor::format_name;

namespace {
std::string operator_label(compositor::Operator op) {
  return op == kUserOperator ? "a user operator" : std::string(compositor::operator_name(op));
}
}  // namespace

RoutingRecord make_record(std::int32_t rank, std::uint32_t frame, const Rect& declared,
                          std::int32_t layer, compositor::PixelFormat format,
                          compositor::Operator op, std::int32_t image) noexcept {
  RoutingRecord r;
  r.flags = record_flags(format, op, declared.empty(), image);
  r.rank = rank;
  r.x = declared.x;
  r.y = declared.y;
  r.width = static_cast<std::uint32_t>(declared.w);
  r.height = static_cast<std::uint32_t>(declared.h);
  r.layer = layer;
  r.frame = frame;
  return r;
}

std::string check_record(const RoutingRecord& rec, std::int32_t r, std::uint32_t frame,
                         compositor::PixelFormat format, compositor::Operator op,
                         std::int32_t image) {
  const std::string who = "rank " + std::to_string(r);
  if (rec.version != kRecordVersion || rec.rank != r || record_image(rec) != image)
    return who + " sent a routing record of version " + std::to_string(rec.version) + " for rank " +
           std::to_string(rec.rank) + " image " + std::to_string(record_image(rec)) +
           " where image " + std::to_string(image) + " was due";
  if (record_format(rec) != format || record_operator(rec) != op)
    return who + " composites " + std::string(format_name(record_format(rec))) + " with " +
           operator_label(record_operator(rec)) + ", this rank " +
           std::string(format_name(format)) + " with " + operator_label(op) +
           " (every rank must use the same config)";
  if (rec.frame != frame) return who + " is at frame " + std::to_string(rec.frame);
  return {};
}

}  // namespace tw::routing
