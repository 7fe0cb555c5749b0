// tilewire::mpi: a Bootstrap over an MPI communicator, the way IceT takes
// one, so that a renderer's own communicator (a sub-communicator too) is
// the job: its ranks, its size, its collectives; no TW_* variables and no
// TCP rendezvous.
//
//   MPI_Init(&argc, &argv);
//   auto boot = tw::mpi::bootstrap(MPI_COMM_WORLD);          // collective over comm
//   auto dev = tw::verbs::Device::open("", tw::mpi::device_options(*boot));
//   tw::pipeline::Pipeline p(*dev, *boot, config);
//   ...                                                      // destroy p, dev, boot,
//   MPI_Finalize();                                          // then finalize
#pragma once

#include <mpi.h>

#include <memory>

#include "tilewire/verbs/bootstrap.hpp"
#include "tilewire/verbs/device.hpp"

namespace tw::mpi {

// Collective over `comm` (duplicated: tilewire's traffic never meets the
// caller's). Rank and size are the communicator's; the job key, made on its
// rank 0 and broadcast, is new for every call, so two communicators on one
// host never share shared-memory segments. Throws tw::Error naming the MPI
// call that failed. MPI must be initialised; destroy the Bootstrap before
// MPI_Finalize.
std::unique_ptr<verbs::Bootstrap> bootstrap(MPI_Comm comm);

// The device options of this bootstrap's rank and job.
verbs::DeviceOptions device_options(const verbs::Bootstrap& boot);

}  // namespace tw::mpi
