// Transport URIs, the ibverbs probe and the SIMD report: the pieces of tw-info.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <algorithm>

#include "tilewire/compositor/simd.hpp"
#include "tilewire/verbs/device.hpp"
#include "tilewire/verbs/probe.hpp"
#include "tilewire/verbs/uri.hpp"

namespace tw::verbs {
namespace {

bool host_has_uverbs() {
  struct stat st {};
  return stat("/sys/class/infiniband_verbs", &st) == 0;
}

// What Uri::parse says of `text`: its error, or "no error".
std::string msg(const char* text) {
  try {
    Uri::parse(text);
  } catch (const Error& e) {
    return std::string(e.what());
  }
  return std::string("no error");
}

TEST(Uri, ParsesEveryForm) {
  EXPECT_EQ(Uri::parse("shm").transport, Transport::shm);
  EXPECT_EQ(Uri::parse("auto").transport, Transport::automatic);
  const Uri a = Uri::parse("ibverbs:rxe0");
  EXPECT_EQ(a.transport, Transport::ibverbs);
  EXPECT_EQ(a.device, "rxe0");
  EXPECT_EQ(a.port, 1);
  EXPECT_FALSE(a.gid_index.has_value());
  const Uri b = Uri::parse("ibverbs:mlx5_0:2:3");
  EXPECT_EQ(b.device, "mlx5_0");
  EXPECT_EQ(b.port, 2);
  ASSERT_TRUE(b.gid_index.has_value());
  EXPECT_EQ(*b.gid_index, 3);
  EXPECT_EQ(b.to_string(), "ibverbs:mlx5_0:2:3");
  EXPECT_EQ(Uri::parse("ibverbs").device, "");
}

TEST(Uri, ParsesTwoRails) {
  const Uri u = Uri::parse("ibverbs:rxe0+mlx5_1:2:3");
  EXPECT_EQ(u.device, "rxe0");
  EXPECT_EQ(u.port, 1);
  ASSERT_EQ(u.more_rails.size(), 1U);
  EXPECT_EQ(u.more_rails[0].device, "mlx5_1");
  EXPECT_EQ(u.more_rails[0].port, 2);
  EXPECT_EQ(u.more_rails[0].gid_index, 3);
  EXPECT_EQ(u.to_string(), "ibverbs:rxe0:1+mlx5_1:2:3");
  EXPECT_EQ(Uri::parse(u.to_string()).to_string(), u.to_string());
  EXPECT_TRUE(Uri::parse("ibverbs:rxe0").more_rails.empty());
}

TEST(Uri, RejectsBadRails) {
  EXPECT_NE(msg("ibverbs:a+b+c").find("more than 2 rails"), std::string::npos);
  EXPECT_NE(msg("ibverbs:rxe0+").find("every rail needs its device named"), std::string::npos);
  EXPECT_NE(msg("ibverbs:+rxe1").find("every rail needs its device named"), std::string::npos);
  EXPECT_NE(msg("ibverbs:rxe0:1+rxe0").find("rail rxe0 port 1 is named twice"), std::string::npos);
  EXPECT_NE(msg("ibverbs:rxe0+rxe1:x").find("port 'x'"), std::string::npos);
  EXPECT_EQ(msg("ibverbs:rxe0:1+rxe0:2"), "no error");  // two ports of one device
}

TEST(Uri, RejectsBadInputNamingThePart) {
  EXPECT_NE(msg("tcp://host").find("bad transport URI 'tcp://host'"), std::string::npos);
  EXPECT_NE(msg("ibverbs:rxe0:x").find("port 'x'"), std::string::npos);
  EXPECT_NE(msg("ibverbs:rxe0:0").find("port '0'"), std::string::npos);
  EXPECT_NE(msg("ibverbs:rxe0:1:-2").find("GID index '-2'"), std::string::npos);
  EXPECT_NE(msg("ibverbs:rxe0:1:1:9").find("unexpected '9'"), std::string::npos);
  EXPECT_NE(msg("ibverbsx").find("expected 'shm'"), std::string::npos);
}

TEST(Device, UnknownUriIsAClearError) {
  EXPECT_THROW(Device::open("infiniband"), Error);
}

TEST(Probe, TransportListContainsShm) {
  const auto t = transports_built();
  EXPECT_NE(std::find(t.begin(), t.end(), "shm"), t.end());
  EXPECT_NE(std::find(t.begin(), t.end(), "ibverbs"), t.end());
}

TEST(Probe, SaysWhyThereIsNoDevice) {
  const IbverbsProbe p = probe_ibverbs();
  if (host_has_uverbs()) {
    // In the soft-RoCE guest: devices are there and described.
    ASSERT_TRUE(p.available) << p.reason;
    EXPECT_FALSE(p.devices.empty());
    for (const auto& d : p.devices)
      EXPECT_FALSE(d.ports.empty()) << d.name;
  } else {
    EXPECT_FALSE(p.available);
    EXPECT_TRUE(p.devices.empty());
    EXPECT_NE(p.reason.find("no RDMA support"), std::string::npos) << p.reason;
    EXPECT_NE(p.reason.find("ibv_get_device_list"), std::string::npos) << p.reason;
  }
}

TEST(Device, IbverbsWithoutRdmaSaysSo) {
  // One rail and two: the second rail's device is named as the first's is.
  for (const char* missing : {"ibverbs:no_such_device0", "ibverbs:rxe0+no_such_device0"}) {
    if (!host_has_uverbs()) break;
    try {
      Device::open(missing);
      FAIL() << "opened a device that does not exist: " << missing;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find("no RDMA device named 'no_such_device0'"),
                std::string::npos)
          << e.what();
    }
  }
  if (host_has_uverbs()) return;
  for (const char* uri : {"ibverbs:rxe0", "ibverbs:rxe0+rxe1"}) {
    try {
      Device::open(uri);
      FAIL() << uri << " opened on a host without RDMA";
    } catch (const Error& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("ENOSYS"), std::string::npos) << m;
      EXPECT_NE(m.find("no RDMA support"), std::string::npos) << m;
    }
  }
}

TEST(Device, AutoFallsBackToShmWithoutRdma) {
  auto d = Device::open("auto");
  if (!host_has_uverbs()) {
    EXPECT_EQ(d->transport(), Transport::shm);
  }
  EXPECT_FALSE(d->describe().empty());
}

// The level the kernels run is one the CPU can run, and follows what the CPU
// reports: AVX2 or wider wherever the CPU has AVX2.
TEST(Simd, KernelLevelMatchesTheCpu) {
  const std::string cpu = compositor::cpu_simd_level();
  const auto runnable = compositor::runnable_kernel_levels();
  const compositor::KernelLevel level = compositor::best_kernel_level();
  EXPECT_NE(std::find(runnable.begin(), runnable.end(), level), runnable.end());
  if (cpu == "avx2" || cpu == "avx512bw") {
    EXPECT_NE(level, compositor::KernelLevel::scalar);
  } else {
    EXPECT_EQ(level, compositor::KernelLevel::scalar);
  }
}

}  // namespace
}  // namespace tw::verbs
