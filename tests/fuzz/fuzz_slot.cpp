// libFuzzer target: a whole ring slot as a buggy or hostile peer could write
// it (slot header and packet), through the real receive path: written into a
// ChannelReceiver's ring over the loopback transport with write_with_imm,
// taken by the hub's completion, read by peek(), then the packet check
// (fuzz_frame.hpp: the frame from the first bytes, the oracle for what is
// accepted). A slot whose header is refused marks the channel corrupt (the
// stage engine then fails the frame naming the peer); the target starts a
// new channel for the next input.
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <memory>
#include <span>
#include <string>

#include "fuzz_frame.hpp"
#include "tilewire/testing/loopback.hpp"
#include "tilewire/verbs/channel.hpp"
#include "tilewire/verbs/device.hpp"

namespace {

using namespace tw::verbs;

constexpr ChannelConfig kRing{4, 4096, 1};  // credit back after every slot

// Rank 0 writes slots into rank 1's ring, both in this process.
struct Pair {
  std::unique_ptr<Device> writer_dev, reader_dev;
  std::unique_ptr<CompletionQueue> writer_cq, reader_cq;
  std::unique_ptr<Endpoint> writer, reader;
  std::unique_ptr<MemoryRegion> slot, credit;
  std::unique_ptr<ChannelReceiver> rx;
  std::unique_ptr<ChannelHub> hub;
  RemoteBuffer ring{};
  std::string job;

  explicit Pair(int generation) : job("fuzz-slot-" + std::to_string(generation)) {
    writer_dev = Device::open("loop", {0, job});
    reader_dev = Device::open("loop", {1, job});
    writer_cq = writer_dev->create_completion_queue(256);
    reader_cq = reader_dev->create_completion_queue(256);
    const EndpointOptions eo{64, 64};
    writer = writer_dev->create_endpoint(*writer_cq, 1, eo);
    reader = reader_dev->create_endpoint(*reader_cq, 0, eo);
    writer->connect(reader->address());
    reader->connect(writer->address());
    slot = writer_dev->allocate(kRing.slot_bytes);
    credit = writer_dev->allocate(kCreditRegionBytes);
    rx = std::make_unique<ChannelReceiver>(*reader_dev, *reader, kRing);
    // A sender's blob: its credit region, then its slot count.
    const auto word = credit->remote().slice(0, kCreditRegionBytes).to_bytes();
    Blob sender(word.begin(), word.end());
    sender.resize(sender.size() + sizeof(std::uint32_t));
    std::memcpy(sender.data() + word.size(), &kRing.slots, sizeof(std::uint32_t));
    rx->connect(sender);
    ring = RemoteBuffer::from_bytes(rx->blob());
    hub = std::make_unique<ChannelHub>(*reader_cq);
    hub->attach(*rx);
  }
  Pair(const Pair&) = delete;
  Pair& operator=(const Pair&) = delete;
  ~Pair() {  // users before what they use, then the fabric itself
    hub.reset();
    rx.reset();
    slot.reset();
    credit.reset();
    reader.reset();
    writer.reset();
    reader_cq.reset();
    writer_cq.reset();
    reader_dev.reset();
    writer_dev.reset();
    loopback::reset(job);
  }
};

int generation = 0;
std::unique_ptr<Pair> pair;

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using tw::fuzz::check;
  if (!pair) pair = std::make_unique<Pair>(generation++);
  tw::fuzz::Reader in{data, size};
  tw::pipeline::FrameWork w;
  tw::pipeline::Layout l;
  tw::fuzz::read_frame(in, w, l);
  // Mostly the sequence number the receiver expects (so the payload is
  // reached); otherwise whatever the input says.
  const bool right_seq = in.next(0, 3) != 0;
  const std::size_t len = std::min<std::size_t>(in.n, kRing.slot_bytes);
  Pair& p = *pair;
  const std::uint64_t expected = p.rx->consumed();
  std::memcpy(p.slot->data(), in.p, len);
  if (right_seq && len >= sizeof(std::uint64_t))
    std::memcpy(p.slot->data(), &expected, sizeof(expected));
  const std::size_t at = (expected % kRing.slots) * kRing.slot_bytes;
  check(p.writer->write_with_imm(0, *p.slot, 0, len, p.ring, at,
                                 static_cast<std::uint32_t>(expected & kCounterImmMask),
                                 false) == Status::ok);
  check(p.hub->progress() == Status::ok);

  const auto m = p.rx->peek();
  if (m) {
    // What peek() hands out: this slot's message, inside the slot.
    check(m->seq == expected);
    check(m->payload.size() <= kRing.slot_bytes - sizeof(SlotHeader));
    tw::pipeline::PacketView v;
    if (check_packet(w, m->payload, v).empty()) tw::fuzz::check_accepted(w, l, m->payload, v);
    // The credit it returns lands in the writer's word; its completion is
    // drained so the writer's queue stays short.
    check(p.writer->post_recv(0, nullptr, 0, 0) == Status::ok);
    check(p.rx->release() == Status::ok);
    Completion done[8];
    while (p.writer_cq->poll(done) > 0) {
    }
    return 0;
  }
  // Refused (a header with another sequence or a length past the slot): the
  // channel is marked corrupt, never read past; start a fresh one.
  check(p.rx->corrupt());
  pair.reset();
  return 0;
}
