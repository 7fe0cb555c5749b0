// tw::Error (tilewire::core): what every setup path throws. The message names
// the failed call, the errno or verbs status text, the device and the peer
// rank where those are known; data paths return a status instead.
#pragma once

#include <stdexcept>
#include <string>
#include <string_view>

namespace tw {

class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& what) : std::runtime_error(what) {}
};

// "<call> failed [context]: <strerror(err)>" (the errno-taking setup helper).
[[noreturn]] void throw_errno(std::string_view call, int err, std::string_view context = {});

}  // namespace tw
