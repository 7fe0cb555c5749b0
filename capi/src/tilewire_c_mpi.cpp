// tw_context_open_mpi (tilewire/tilewire_mpi.h): a context whose bootstrap
// is an MPI communicator's (tilewire::mpi).
#include "tilewire/tilewire_mpi.h"

#include "handles.hpp"
#include "tilewire/mpi/bootstrap.hpp"

extern "C" tw_status tw_context_open_mpi(MPI_Comm comm, const char* transport, tw_context** out) {
  if (out == nullptr) return tw::capi::fail(TW_ERROR_ARGUMENT, "tw_context_open_mpi: out is NULL");
  *out = nullptr;
  auto ctx = std::make_unique<tw_context>();
  const tw_status s = tw::capi::guarded([&] {
    ctx->boot = tw::mpi::bootstrap(comm);
    ctx->config.rank = ctx->boot->rank();
    ctx->config.size = ctx->boot->size();
    ctx->config.job_key = ctx->boot->job_key();
    ctx->device = tw::verbs::Device::open(transport != nullptr ? transport : "",
                                          tw::mpi::device_options(*ctx->boot));
    ctx->description = ctx->device->describe();
  });
  if (s == TW_OK) {
    *out = ctx.release();
    tw::capi::Handles::get().add(*out);
  }
  return s;
}
