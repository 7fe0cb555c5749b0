// Device: an open transport (rdma-core device or shared memory), the factory of
// memory regions, completion queues and endpoints.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "tilewire/verbs/completion_queue.hpp"
#include "tilewire/verbs/endpoint.hpp"
#include "tilewire/verbs/memory_region.hpp"
#include "tilewire/verbs/peer_watch.hpp"
#include "tilewire/verbs/uri.hpp"

namespace tw::verbs {

struct DeviceLimits {
  std::size_t max_message = 0;  // largest single work request; larger writes are split
  std::size_t max_inline = 0;   // payloads up to this go inline (no DMA read of the source)
  std::uint32_t mtu = 0;        // active path MTU in bytes (0 for shm)
};

// Who we are in the job: the shm backend names its socket after it, both
// backends name the rank in errors.
struct DeviceOptions {
  int rank = 0;
  std::string job_key;  // shared by all ranks of one job (TW_JOB_KEY)
};

struct EndpointOptions {
  std::uint32_t send_depth = 256;  // outstanding send-side work requests
  std::uint32_t recv_depth = 256;  // receives that may be posted at once
  // Set: a connect() that waits for the peer (the shm handshake) gives up
  // with "peer lost" as soon as this job's liveness knows it gone.
  const PeerWatch* liveness = nullptr;
};

class Device {
 public:
  virtual ~Device() = default;
  Device(const Device&) = delete;
  Device& operator=(const Device&) = delete;

  // Opens `uri` (see uri.hpp). An empty uri means TW_TRANSPORT, else "auto";
  // "auto" prints nothing itself: call describe() to say which was chosen.
  static std::unique_ptr<Device> open(std::string_view uri, const DeviceOptions& options = {});

  virtual Transport transport() const noexcept = 0;
  // Resolved name, e.g. "ibverbs:rxe0:1:1" or "shm".
  virtual std::string name() const = 0;
  // One line for benchmark headers: name, link layer, MTU, GID.
  virtual std::string describe() const = 0;
  virtual DeviceLimits limits() const noexcept = 0;
  int rank() const noexcept { return options_.rank; }
  // Connections that moved off a failed rail so far (two-rail devices,
  // ibverbs:A+B; 0 on every other).
  virtual std::uint64_t connections_moved() const noexcept { return 0; }

  // Memory the device owns, page aligned and zeroed; exportable with remote().
  virtual std::unique_ptr<MemoryRegion> allocate(std::size_t bytes) = 0;
  // Memory only this rank writes, a source of its writes to peers (a
  // channel's staging slots), page aligned and zeroed: on ibverbs
  // registered without remote access, so no key to it lets a peer write it
  // (a write there fails on the writer's side as a bad key). shm and loop
  // give allocate()'s memory: there a peer maps the arena whole
  // (docs/SECURITY.md).
  virtual std::unique_ptr<MemoryRegion> allocate_local(std::size_t bytes) {
    return allocate(bytes);
  }
  // Caller memory. On shm it can be a write source but not a remote target.
  virtual std::unique_ptr<MemoryRegion> register_memory(void* data, std::size_t bytes) = 0;
  virtual std::unique_ptr<CompletionQueue> create_completion_queue(int depth) = 0;
  // The endpoint must not outlive `cq` or this device.
  virtual std::unique_ptr<Endpoint> create_endpoint(CompletionQueue& cq, int peer,
                                                    const EndpointOptions& options = {}) = 0;

 protected:
  explicit Device(DeviceOptions options) : options_(std::move(options)) {}
  const DeviceOptions& options() const noexcept { return options_; }

 private:
  DeviceOptions options_;
};

}  // namespace tw::verbs
