// throw_errno: the one place an errno becomes a tw::Error message.
#include "tilewire/core/error.hpp"

#include <cstring>

namespace tw {

void throw_errno(std::string_view call, int err, std::string_view context) {
  std::string msg(call);
  msg += " failed";
  if (!context.empty()) {
    msg += " ";
    msg += context;
  }
  msg += ": ";
  msg += std::strerror(err);
  throw Error(msg);
}

}  // namespace tw
