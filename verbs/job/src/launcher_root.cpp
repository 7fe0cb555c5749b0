// The bootstrap root's address from the launcher (launcher_root.hpp):
// PMIx's key-value store, or Slurm's step (its first node runs rank 0 under
// srun's block distribution; the port is a hash of the job and step ids,
// so every rank computes the same without talking).
#include "launcher_root.hpp"

#include <arpa/inet.h>
#include <ifaddrs.h>
#include <net/if.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <string_view>

#include "tilewire/core/error.hpp"
#include "tilewire/core/unique_fd.hpp"
#include "tilewire/verbs/bootstrap.hpp"

#ifdef TW_HAVE_PMIX
#include <pmix.h>
#endif

namespace tw::verbs {

std::string first_host_of(std::string_view list) {
  // "node[03-05,07],login1": the first name, its first number with its
  // zero padding; a plain "a,b" gives "a".
  const auto cut = list.find_first_of(",[");
  if (cut == std::string_view::npos || list[cut] == ',') return std::string(list.substr(0, cut));
  const auto end = list.find_first_of(",-]", cut + 1);
  if (end == std::string_view::npos)
    throw Error("bootstrap: Slurm hostlist '" + std::string(list) + "' has an unclosed '['");
  return std::string(list.substr(0, cut)) + std::string(list.substr(cut + 1, end - cut - 1));
}

namespace detail {
namespace {

const char* env(const char* name) {
  const char* v = std::getenv(name);
  return v != nullptr && *v != '\0' ? v : nullptr;
}

// This host's address for other hosts: the first IPv4 address of an
// interface that is up and not loopback, else 127.0.0.1 (one host).
std::string local_address() {
  ifaddrs* all = nullptr;
  if (getifaddrs(&all) != 0) return "127.0.0.1";
  std::string found = "127.0.0.1";
  for (const ifaddrs* a = all; a != nullptr; a = a->ifa_next) {
    if (a->ifa_addr == nullptr || a->ifa_addr->sa_family != AF_INET) continue;
    if ((a->ifa_flags & IFF_UP) == 0 || (a->ifa_flags & IFF_LOOPBACK) != 0) continue;
    char text[INET_ADDRSTRLEN] = {};
    const auto* in = reinterpret_cast<const sockaddr_in*>(a->ifa_addr);
    if (inet_ntop(AF_INET, &in->sin_addr, text, sizeof text) != nullptr) {
      found = text;
      break;
    }
  }
  freeifaddrs(all);
  return found;
}

// A port that was free a moment ago on every address (the root binds it
// again at once, SO_REUSEADDR).
std::uint16_t free_port() {
  UniqueFd s(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  if (!s) throw_errno("socket", errno, "(bootstrap: a port for the root)");
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_ANY);
  socklen_t len = sizeof a;
  if (bind(s.get(), reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0 ||
      getsockname(s.get(), reinterpret_cast<sockaddr*>(&a), &len) != 0)
    throw_errno("bind/getsockname", errno, "(bootstrap: a port for the root)");
  return ntohs(a.sin_port);
}

std::optional<LauncherRoot> slurm_root() {
  const char* job = env("SLURM_JOB_ID");
  const char* list = env("SLURM_STEP_NODELIST");
  if (list == nullptr) list = env("SLURM_JOB_NODELIST");
  if (job == nullptr || list == nullptr) return std::nullopt;
  const char* step = env("SLURM_STEP_ID");
  const std::string id = std::string(job) + "." + (step != nullptr ? step : "0");
  // FNV-1a of the step's id into the ports above the usual services and
  // below Linux's ephemeral range (32768-60999).
  std::uint64_t h = 1469598103934665603ULL;
  for (const char c : id)
    h = (h ^ static_cast<unsigned char>(c)) * 1099511628211ULL;
  LauncherRoot r;
  r.host = first_host_of(list);
  r.port = static_cast<std::uint16_t>(20000 + h % 12000);
  r.job_key = "slurm-" + id;
  r.via = "Slurm (" + std::string(list) + ", step " + id + ")";
  return r;
}

#ifdef TW_HAVE_PMIX
std::string pmix_failed(const char* call, pmix_status_t rc) {
  return std::string("bootstrap: ") + call +
         " failed under the launcher's PMIx server: " + PMIx_Error_string(rc);
}

std::optional<LauncherRoot> pmix_root(int rank, std::chrono::milliseconds timeout) {
  if (env("PMIX_NAMESPACE") == nullptr) return std::nullopt;  // no PMIx server started us
  pmix_proc_t me;
  pmix_status_t rc = PMIx_Init(&me, nullptr, 0);
  if (rc != PMIX_SUCCESS) throw Error(pmix_failed("PMIx_Init", rc));
  struct Finalize {
    ~Finalize() { PMIx_Finalize(nullptr, 0); }
  } finalize;
  if (static_cast<int>(me.rank) != rank)
    throw Error("bootstrap: PMIx says this process is rank " + std::to_string(me.rank) +
                ", the launcher's variables say " + std::to_string(rank));
  constexpr const char* kKey = "tw.bootstrap.root";
  if (rank == 0) {
    const std::string value = local_address() + ":" + std::to_string(free_port());
    pmix_value_t v;
    PMIX_VALUE_LOAD(&v, value.c_str(), PMIX_STRING);
    rc = PMIx_Put(PMIX_GLOBAL, kKey, &v);
    PMIX_VALUE_DESTRUCT(&v);
    if (rc != PMIX_SUCCESS) throw Error(pmix_failed("PMIx_Put", rc));
    if ((rc = PMIx_Commit()) != PMIX_SUCCESS) throw Error(pmix_failed("PMIx_Commit", rc));
  }
  // Every rank: a fence that collects the data, then rank 0's value.
  bool collect = true;
  int seconds = static_cast<int>(std::max<std::int64_t>(1, timeout.count() / 1000));
  pmix_info_t info[2];
  PMIX_INFO_LOAD(&info[0], PMIX_COLLECT_DATA, &collect, PMIX_BOOL);
  PMIX_INFO_LOAD(&info[1], PMIX_TIMEOUT, &seconds, PMIX_INT);
  rc = PMIx_Fence(nullptr, 0, info, 2);
  if (rc != PMIX_SUCCESS) throw Error(pmix_failed("PMIx_Fence (every rank's arrival)", rc));
  pmix_proc_t root;
  PMIX_LOAD_PROCID(&root, me.nspace, 0);
  pmix_value_t* got = nullptr;
  rc = PMIx_Get(&root, kKey, &info[1], 1, &got);
  if (rc != PMIX_SUCCESS || got == nullptr || got->type != PMIX_STRING)
    throw Error(pmix_failed("PMIx_Get (the root's address)", rc));
  const std::string text = got->data.string;
  PMIX_VALUE_RELEASE(got);
  const auto colon = text.rfind(':');
  LauncherRoot r;
  r.host = text.substr(0, colon);
  r.port = static_cast<std::uint16_t>(std::atoi(text.c_str() + colon + 1));
  r.job_key = std::string("pmix-") + me.nspace;
  r.via = "PMIx (namespace " + std::string(me.nspace) + ")";
  return r;
}
#endif

}  // namespace

std::optional<LauncherRoot> launcher_root(int rank, std::chrono::milliseconds timeout) {
#ifdef TW_HAVE_PMIX
  if (auto r = pmix_root(rank, timeout)) return r;
#else
  (void)timeout;
  (void)rank;
#endif
  return slurm_root();
}

}  // namespace detail
}  // namespace tw::verbs
