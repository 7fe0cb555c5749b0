// A file written whole or not at all. The bytes go to "PATH.partial-PID";
// commit() flushes and closes it (where a full disk shows) and renames it
// over PATH, so a reader never sees half a frame, and a failure leaves no
// truncated file behind: the partial one is removed and the error names the
// path and errno.
#pragma once

#include <cstdio>
#include <string>

namespace tw {

class AtomicFile {
 public:
  // Throws tw::Error "cannot create PATH: why".
  explicit AtomicFile(std::string path);
  ~AtomicFile();  // removes the partial file unless committed
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::FILE* get() const noexcept { return file_; }
  const std::string& path() const noexcept { return path_; }
  // Flush, close, rename; throws tw::Error "writing PATH: why".
  void commit();
  // A writer's own failure (errno `err`, 0 for none): removes the partial
  // file and throws tw::Error "writing PATH: what[: why]".
  [[noreturn]] void fail(const std::string& what, int err);

 private:
  std::string path_, partial_;
  std::FILE* file_ = nullptr;
};

}  // namespace tw
