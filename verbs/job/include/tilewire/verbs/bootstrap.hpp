// Bootstrap: rank, size and a TCP rendezvous on the root rank, for exchanging
// endpoint addresses and memory keys before any RDMA traffic; or, given
// collectives of the launcher's (an MPI communicator: tilewire/mpi), those.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include <sys/socket.h>

#include "tilewire/core/clock.hpp"
#include "tilewire/core/knobs.hpp"
#include "tilewire/core/unique_fd.hpp"
#include "tilewire/verbs/peer_watch.hpp"

namespace tw::verbs {

struct BootstrapConfig {
  int rank = 0;
  int size = 1;
  std::string root_host = "127.0.0.1";  // rank 0 listens here
  std::uint16_t root_port = 0;
  std::string job_key;  // every rank of the job must carry the same
  // Deadline of each step (connect, each exchange). TW_BOOTSTRAP_TIMEOUT_MS.
  std::chrono::milliseconds timeout{core::knob_default("TW_BOOTSTRAP_TIMEOUT_MS")};

  // From TW_RANK/TW_SIZE/TW_ROOT=host:port/TW_JOB_KEY, or the variables of
  // Open MPI's mpirun (OMPI_COMM_WORLD_RANK/SIZE), PMI (PMI_RANK/PMI_SIZE) or
  // Slurm's srun (SLURM_PROCID/SLURM_NTASKS). No variables: one rank alone.
  // Without TW_ROOT the root's address comes from the launcher: PMIx (Open
  // MPI's mpirun, srun --mpi=pmix) where tilewire was built with it, else
  // Slurm's step (its first node, a port from the job and step ids).
  static BootstrapConfig from_environment();
};

using Blob = std::vector<std::byte>;

class Liveness;

// The first host of a Slurm hostlist ("node[03-05,07],login1" gives
// "node03"): the node srun puts rank 0 on. Throws tw::Error on a bad list.
std::string first_host_of(std::string_view slurm_hostlist);

// What a Bootstrap's collectives run over when not its own TCP rendezvous:
// every rank of the job calls each collective in the same order.
class BootstrapCollectives {
 public:
  virtual ~BootstrapCollectives() = default;
  virtual std::vector<Blob> allgather(std::span<const std::byte> mine) = 0;
  virtual std::vector<Blob> alltoall(const std::vector<Blob>& to_peer) = 0;
  virtual void barrier() = 0;
};

class Bootstrap final : public PeerWatch {
 public:
  explicit Bootstrap(BootstrapConfig config);
  // The collectives given (rank, size and job key from `config`; its root
  // address is not used): no TCP rendezvous.
  Bootstrap(BootstrapConfig config, std::unique_ptr<BootstrapCollectives> collectives);
  ~Bootstrap() override;
  Bootstrap(const Bootstrap&) = delete;
  Bootstrap& operator=(const Bootstrap&) = delete;

  int rank() const noexcept { return config_.rank; }
  int size() const noexcept { return config_.size; }
  const std::string& job_key() const noexcept { return config_.job_key; }

  // Every rank's blob, in rank order (blobs may differ in length).
  std::vector<Blob> allgather(std::span<const std::byte> mine);
  // to_peer[j] goes to rank j; returns from_peer[i] sent by rank i to us.
  std::vector<Blob> alltoall(const std::vector<Blob>& to_peer);
  void barrier();

  // A rank of the job whose process ended without leaving (killed, crashed),
  // or -1, learnt from the liveness connections (verbs/job/src/liveness.hpp)
  // within milliseconds whatever the transport reports; and what was seen.
  // Only the TCP rendezvous has them (a launcher's collectives: always -1).
  int lost_rank() const noexcept;
  std::string lost_reason() const;
  // Every rank lost, not only the first (PeerWatch): a second dead peer is
  // named as soon as it is heard of.
  bool is_lost(int rank) const noexcept override;
  std::string lost_reason(int rank) const override;
  // A connection to rank `suspect` failed: the rank to name. When a rank
  // dies, the survivors that learn of it first fail their frame and leave,
  // and their connections break too; a survivor that sees such a break
  // before the liveness's word would name a rank that is alive and well.
  // So this waits up to one liveness slice for the liveness to name the
  // first rank lost, and returns that, else `suspect`. Without liveness
  // (a launcher's collectives): `suspect` at once. `what` is what failed
  // towards the suspect; the reason given says both when they differ.
  struct Blamed {
    int rank;
    std::string why;
  };
  Blamed blame(int suspect, const std::string& what) const;

  // This rank's IPv4 address (network order) as its TCP rendezvous reaches
  // the root, the interface other ranks reach it on; 0 without one (a
  // launcher's collectives, one rank alone).
  std::uint32_t local_ipv4() const noexcept;
  std::chrono::milliseconds timeout() const noexcept { return config_.timeout; }

 private:
  BootstrapConfig config_;
  std::unique_ptr<BootstrapCollectives> collectives_;
  std::vector<UniqueFd> sockets_;  // root: one per rank (index = rank); others: [0] = root
  std::unique_ptr<Liveness> liveness_;
  void start_liveness(const sockaddr_storage& addr, socklen_t addr_len, Deadline d);
  void accept_ranks(const sockaddr_storage& addr, socklen_t addr_len, Deadline d);
  void join_root(const sockaddr_storage& addr, socklen_t addr_len, Deadline d);
  void send_frame(int sock, std::span<const std::byte> data, int peer, Deadline d);
  Blob recv_frame(int sock, int peer, Deadline d);
};

}  // namespace tw::verbs
