// Socket helpers of the shm handshake.
#include "shm_handshake.hpp"

#include <poll.h>

#include <algorithm>
#include <cerrno>
#include <cstddef>
#include <cstring>

#include "tilewire/core/error.hpp"

namespace tw::verbs::detail {

sockaddr_un abstract_addr(const std::string& name, socklen_t& len) {
  sockaddr_un a{};
  a.sun_family = AF_UNIX;
  if (name.size() + 1 > sizeof(a.sun_path)) throw Error("shm: socket name too long: " + name);
  a.sun_path[0] = '\0';  // abstract namespace: no file system entry
  std::memcpy(a.sun_path + 1, name.data(), name.size());
  len = static_cast<socklen_t>(offsetof(sockaddr_un, sun_path) + 1 + name.size());
  return a;
}

void send_hello(int sock, const ShmHello& h, int fd_a, int fd_b, int peer) {
  msghdr msg{};
  iovec iov{const_cast<ShmHello*>(&h), sizeof(h)};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  alignas(cmsghdr) char control[CMSG_SPACE(2 * sizeof(int))] = {};
  if (fd_a >= 0) {
    msg.msg_control = control;
    msg.msg_controllen = sizeof(control);
    cmsghdr* cm = CMSG_FIRSTHDR(&msg);
    cm->cmsg_level = SOL_SOCKET;
    cm->cmsg_type = SCM_RIGHTS;
    cm->cmsg_len = CMSG_LEN(2 * sizeof(int));
    const int fds[2] = {fd_a, fd_b};
    std::memcpy(CMSG_DATA(cm), fds, sizeof(fds));
  }
  if (sendmsg(sock, &msg, MSG_NOSIGNAL) != static_cast<ssize_t>(sizeof(h))) {
    throw_errno("sendmsg", errno, "(shm handshake with rank " + std::to_string(peer) + ")");
  }
}

bool recv_hello(int sock, ShmHello& h, UniqueFd fds[2], Deadline deadline, int peer) {
  pollfd p{sock, POLLIN, 0};
  for (;;) {
    const int r = ::poll(&p, 1, deadline.poll_timeout_ms());
    if (r > 0) break;
    if (r == 0) return false;
    if (errno != EINTR) throw_errno("poll", errno, "(shm handshake)");
  }
  msghdr msg{};
  iovec iov{&h, sizeof(h)};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  alignas(cmsghdr) char control[CMSG_SPACE(2 * sizeof(int))] = {};
  msg.msg_control = control;
  msg.msg_controllen = sizeof(control);
  const ssize_t n = recvmsg(sock, &msg, MSG_CMSG_CLOEXEC);
  if (n != static_cast<ssize_t>(sizeof(h))) {
    throw Error("shm handshake with rank " + std::to_string(peer) +
                ": connection closed or short message (" + std::to_string(n) + " bytes)");
  }
  for (cmsghdr* cm = CMSG_FIRSTHDR(&msg); cm != nullptr; cm = CMSG_NXTHDR(&msg, cm)) {
    if (cm->cmsg_level == SOL_SOCKET && cm->cmsg_type == SCM_RIGHTS) {
      const std::size_t count = (cm->cmsg_len - CMSG_LEN(0)) / sizeof(int);
      int got[2] = {-1, -1};
      std::memcpy(got, CMSG_DATA(cm), std::min<std::size_t>(count, 2) * sizeof(int));
      for (std::size_t i = 0; i < 2; ++i)
        fds[i].reset(got[i]);
    }
  }
  return true;
}

}  // namespace tw::verbs::detail
