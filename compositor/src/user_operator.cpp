// Checking and describing user-defined operators.
#include "tilewire/compositor/user_operator.hpp"

#include <algorithm>

namespace tw::compositor {

namespace {
constexpr std::size_t kMaxNameBytes = 47;
}

bool UserOperator::accepts(PixelFormat f) const noexcept {
  return std::find(formats.begin(), formats.end(), f) != formats.end();
}

std::string UserOperator::check() const {
  const std::string who = "user operator '" + name + "'";
  if (name.empty() || name.size() > kMaxNameBytes)
    return "a user operator's name must have 1-" + std::to_string(kMaxNameBytes) +
           " characters ('" + name + "' has " + std::to_string(name.size()) + ")";
  if (!std::all_of(name.begin(), name.end(), [](char c) { return c > ' ' && c < 127; }))
    return who + ": its name must be printable ASCII without spaces";
  if (!kernel) return who + " has no kernel";
  if (formats.empty()) return who + " accepts no pixel format";
  for (const PixelFormat f : formats)
    if (f != PixelFormat::rgba8 && f != PixelFormat::rgba16 && f != PixelFormat::rgba32f)
      return who + " lists " + std::string(format_name(f)) +
             ": only rgba8, rgba16 and rgba32f reach a kernel";
  if (!commutative && order != UserOrder::front_to_back && order != UserOrder::back_to_front)
    return who + " has no order (front_to_back or back_to_front)";
  return {};
}

std::string UserOperator::describe() const {
  std::string d = name + " (";
  // In the formats' own order, so two ranks listing them differently agree.
  bool first = true;
  for (const PixelFormat f : {PixelFormat::rgba8, PixelFormat::rgba16, PixelFormat::rgba32f}) {
    if (!accepts(f)) continue;
    d += (first ? "" : ", ") + std::string(format_name(f));
    first = false;
  }
  d += commutative                         ? "; commutative"
       : order == UserOrder::front_to_back ? "; front to back"
                                           : "; back to front";
  if (uses_depth) d += "; depth";
  return d + ")";
}

}  // namespace tw::compositor
