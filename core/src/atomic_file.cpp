// A file written whole or not at all (atomic_file.hpp).
#include "tilewire/core/atomic_file.hpp"

#include <unistd.h>

#include <cerrno>
#include <cstring>

#include "tilewire/core/error.hpp"

namespace tw {

AtomicFile::AtomicFile(std::string path)
    : path_(std::move(path)), partial_(path_ + ".partial-" + std::to_string(::getpid())) {
  file_ = std::fopen(partial_.c_str(), "wb");
  if (file_ == nullptr) throw Error("cannot create " + path_ + ": " + std::strerror(errno));
}

AtomicFile::~AtomicFile() {
  if (file_ != nullptr) std::fclose(file_);
  if (!partial_.empty()) ::unlink(partial_.c_str());
}

void AtomicFile::fail(const std::string& what, int err) {
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
  ::unlink(partial_.c_str());
  partial_.clear();
  throw Error("writing " + path_ + ": " + what +
              (err != 0 ? std::string(": ") + std::strerror(err) : ""));
}

void AtomicFile::commit() {
  // A full disk shows at the flush or the close, not at the writes.
  if (std::fflush(file_) != 0 || std::ferror(file_) != 0) fail("flush", errno);
  std::FILE* f = file_;
  file_ = nullptr;
  if (std::fclose(f) != 0) fail("close", errno);
  if (std::rename(partial_.c_str(), path_.c_str()) != 0) fail("rename", errno);
  partial_.clear();
}

}  // namespace tw
