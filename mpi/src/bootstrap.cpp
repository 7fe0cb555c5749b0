// A Bootstrap over an MPI communicator (tilewire/mpi/bootstrap.hpp): the
// collectives are MPI's on a duplicate of the caller's communicator; blobs
// of any length travel as a count exchange, then the bytes.
#include "tilewire/mpi/bootstrap.hpp"

#include <unistd.h>

#include <chrono>
#include <cstring>
#include <numeric>
#include <string>
#include <vector>

#include "tilewire/core/error.hpp"

namespace tw::mpi {
namespace {

void check(int rc, const char* call) {
  if (rc == MPI_SUCCESS) return;
  char text[MPI_MAX_ERROR_STRING] = {};
  int len = 0;
  MPI_Error_string(rc, text, &len);
  throw Error(std::string("tilewire::mpi: ") + call + " failed: " + text);
}

int count_of(std::size_t bytes) {
  if (bytes > static_cast<std::size_t>(std::numeric_limits<int>::max()))
    throw Error("tilewire::mpi: a bootstrap blob of " + std::to_string(bytes) +
                " bytes is larger than an MPI count");
  return static_cast<int>(bytes);
}

std::vector<int> displacements(const std::vector<int>& counts) {
  std::vector<int> d(counts.size(), 0);
  std::size_t total = 0;
  for (std::size_t i = 0; i < counts.size(); ++i) {
    d[i] = count_of(total);
    total += static_cast<std::size_t>(counts[i]);
  }
  (void)count_of(total);
  return d;
}

class MpiCollectives final : public verbs::BootstrapCollectives {
 public:
  explicit MpiCollectives(MPI_Comm comm) {
    check(MPI_Comm_dup(comm, &comm_), "MPI_Comm_dup");
    check(MPI_Comm_size(comm_, &size_), "MPI_Comm_size");
  }
  ~MpiCollectives() override {
    int finalized = 0;
    MPI_Finalized(&finalized);
    if (finalized == 0) MPI_Comm_free(&comm_);
  }
  MpiCollectives(const MpiCollectives&) = delete;
  MpiCollectives& operator=(const MpiCollectives&) = delete;

  MPI_Comm comm() const noexcept { return comm_; }

  std::vector<verbs::Blob> allgather(std::span<const std::byte> mine) override {
    const auto n = static_cast<std::size_t>(size_);
    std::vector<int> counts(n);
    const int my_count = count_of(mine.size());
    check(MPI_Allgather(&my_count, 1, MPI_INT, counts.data(), 1, MPI_INT, comm_), "MPI_Allgather");
    const std::vector<int> at = displacements(counts);
    std::vector<std::byte> all(static_cast<std::size_t>(at.back()) +
                               static_cast<std::size_t>(counts.back()));
    check(MPI_Allgatherv(mine.data(), my_count, MPI_BYTE, all.data(), counts.data(), at.data(),
                         MPI_BYTE, comm_),
          "MPI_Allgatherv");
    std::vector<verbs::Blob> out(n);
    for (std::size_t r = 0; r < n; ++r)
      out[r].assign(all.begin() + at[r], all.begin() + at[r] + counts[r]);
    return out;
  }

  std::vector<verbs::Blob> alltoall(const std::vector<verbs::Blob>& to_peer) override {
    const auto n = static_cast<std::size_t>(size_);
    std::vector<int> send_counts(n), recv_counts(n);
    for (std::size_t r = 0; r < n; ++r)
      send_counts[r] = count_of(to_peer[r].size());
    check(MPI_Alltoall(send_counts.data(), 1, MPI_INT, recv_counts.data(), 1, MPI_INT, comm_),
          "MPI_Alltoall");
    const std::vector<int> send_at = displacements(send_counts),
                           recv_at = displacements(recv_counts);
    std::vector<std::byte> send, recv(static_cast<std::size_t>(recv_at.back()) +
                                      static_cast<std::size_t>(recv_counts.back()));
    for (const verbs::Blob& b : to_peer)
      send.insert(send.end(), b.begin(), b.end());
    check(MPI_Alltoallv(send.data(), send_counts.data(), send_at.data(), MPI_BYTE, recv.data(),
                        recv_counts.data(), recv_at.data(), MPI_BYTE, comm_),
          "MPI_Alltoallv");
    std::vector<verbs::Blob> out(n);
    for (std::size_t r = 0; r < n; ++r)
      out[r].assign(recv.begin() + recv_at[r], recv.begin() + recv_at[r] + recv_counts[r]);
    return out;
  }

  void barrier() override { check(MPI_Barrier(comm_), "MPI_Barrier"); }

 private:
  MPI_Comm comm_ = MPI_COMM_NULL;
  int size_ = 1;
};

}  // namespace

std::unique_ptr<verbs::Bootstrap> bootstrap(MPI_Comm comm) {
  int initialized = 0;
  MPI_Initialized(&initialized);
  if (initialized == 0) throw Error("tilewire::mpi: MPI is not initialised (call MPI_Init first)");
  auto collectives = std::make_unique<MpiCollectives>(comm);
  verbs::BootstrapConfig config;
  check(MPI_Comm_rank(collectives->comm(), &config.rank), "MPI_Comm_rank");
  check(MPI_Comm_size(collectives->comm(), &config.size), "MPI_Comm_size");
  // A key new to this call: rank 0's host, process and clock.
  char key[96] = {};
  if (config.rank == 0) {
    char host[64] = {};
    gethostname(host, sizeof host - 1);
    const auto now = std::chrono::steady_clock::now().time_since_epoch().count();
    std::snprintf(key, sizeof key, "mpi-%s-%d-%lld", host, static_cast<int>(getpid()),
                  static_cast<long long>(now));
  }
  check(MPI_Bcast(key, sizeof key, MPI_CHAR, 0, collectives->comm()), "MPI_Bcast");
  config.job_key = key;
  return std::make_unique<verbs::Bootstrap>(std::move(config), std::move(collectives));
}

verbs::DeviceOptions device_options(const verbs::Bootstrap& boot) {
  return verbs::DeviceOptions{boot.rank(), boot.job_key()};
}

}  // namespace tw::mpi
