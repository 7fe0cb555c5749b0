// free_loopback_port: bind port 0 on loopback and read back what the kernel chose.
#include "loopback_port.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <cerrno>

#include "tilewire/core/error.hpp"
#include "tilewire/core/unique_fd.hpp"

namespace tw::support {

int free_loopback_port() {
  UniqueFd s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (!s) throw_errno("socket", errno, "(looking for a free port)");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t len = sizeof(a);
  if (bind(s.get(), reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0 ||
      getsockname(s.get(), reinterpret_cast<sockaddr*>(&a), &len) != 0)
    throw_errno("bind", errno, "(127.0.0.1, any port)");
  return ntohs(a.sin_port);
}

}  // namespace tw::support
