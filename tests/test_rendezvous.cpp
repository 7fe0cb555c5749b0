// Rendezvous: blobs between two ranks by (peer, tag), a listener that
// refuses what is not a post of this job and keeps serving, and waits that
// name the rank they wait for.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <string>

#include "multiprocess.hpp"
#include "tilewire/core/error.hpp"
#include "tilewire/core/unique_fd.hpp"
#include "tilewire/verbs/rendezvous.hpp"

namespace tw::verbs {
namespace {

using tw::testing::run_ranks;

Blob blob_of(int from, int to, int tag) {
  Blob b(static_cast<std::size_t>(3 + from + tag));
  for (std::size_t i = 0; i < b.size(); ++i)
    b[i] = static_cast<std::byte>(from * 31 + to * 7 + tag + static_cast<int>(i));
  return b;
}

TEST(Rendezvous, BlobsArriveByPeerAndTagInAnyOrder) {
  auto body = [](const BootstrapConfig& c) {
    Bootstrap boot(c);
    Rendezvous rv(boot);
    const Deadline d = Deadline::after(std::chrono::seconds(30));
    for (int tag = 1; tag <= 2; ++tag)
      for (int p = 0; p < c.size; ++p)
        if (p != c.rank) rv.post(p, static_cast<std::uint64_t>(tag), blob_of(c.rank, p, tag), d);
    // Taken in the other order: tag 2 first, peers from the top.
    for (int tag = 2; tag >= 1; --tag)
      for (int p = c.size - 1; p >= 0; --p)
        if (p != c.rank) {
          EXPECT_EQ(rv.take(p, static_cast<std::uint64_t>(tag), d), blob_of(p, c.rank, tag))
              << "from rank " << p << " tag " << tag;
        }
    EXPECT_EQ(rv.refused(), 0U);
    boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(3, body));
}

// A stranger that connects and writes garbage, and one that connects and
// says nothing, get refused; a real post after them is still served.
TEST(Rendezvous, StrangersAreRefusedAndTheListenerKeepsServing) {
  auto body = [](const BootstrapConfig& c) {
    Bootstrap boot(c);
    Rendezvous rv(boot);
    const Deadline d = Deadline::after(std::chrono::seconds(30));
    if (c.rank == 1) {
      const std::string at = rv.address(0);
      const auto colon = at.rfind(':');
      sockaddr_in a{};
      a.sin_family = AF_INET;
      a.sin_port = htons(static_cast<std::uint16_t>(std::stoi(at.substr(colon + 1))));
      inet_pton(AF_INET, at.substr(0, colon).c_str(), &a.sin_addr);
      for (const std::string garbage : {"GET / HTTP/1.1\r\n\r\n-----------------", ""}) {
        UniqueFd s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
        ASSERT_EQ(::connect(s.get(), reinterpret_cast<const sockaddr*>(&a), sizeof(a)), 0);
        if (!garbage.empty()) {
          ASSERT_EQ(::send(s.get(), garbage.data(), garbage.size(), MSG_NOSIGNAL),
                    static_cast<ssize_t>(garbage.size()));
        }
        ::shutdown(s.get(), SHUT_WR);
        char answer = 0;
        EXPECT_EQ(::recv(s.get(), &answer, 1, 0), 1);
        EXPECT_EQ(answer, 1) << "garbage of " << garbage.size() << " bytes was accepted";
      }
      rv.post(0, 7, blob_of(1, 0, 7), d);
    } else {
      EXPECT_EQ(rv.take(1, 7, d), blob_of(1, 0, 7));
      EXPECT_EQ(rv.refused(), 2U);
    }
    boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

TEST(Rendezvous, ATakeThatNothingAnswersNamesThePeerAtItsDeadline) {
  auto body = [](const BootstrapConfig& c) {
    Bootstrap boot(c);
    Rendezvous rv(boot);
    if (c.rank == 0) {
      try {
        (void)rv.take(1, 99, Deadline::after(std::chrono::milliseconds(300)));
        ADD_FAILURE() << "a blob nobody posted was taken";
      } catch (const Error& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("rank 1"), std::string::npos) << m;
        EXPECT_NE(m.find("deadline passed"), std::string::npos) << m;
      }
      EXPECT_THROW(rv.post(5, 1, {}, Deadline::after(std::chrono::seconds(1))), Error);
    }
    boot.barrier();
  };
  tw::testing::expect_all_ok(run_ranks(2, body));
}

}  // namespace
}  // namespace tw::verbs
