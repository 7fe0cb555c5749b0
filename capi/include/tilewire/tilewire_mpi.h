/* tilewire_mpi.h: a tilewire context over an MPI communicator, for C
 * renderers that are MPI programs (in libtilewire_c.so where tilewire was
 * built with MPI). The communicator is the job: its ranks and size; a
 * sub-communicator composites on its own. Destroy the context before
 * MPI_Finalize.
 *
 *   MPI_Init(&argc, &argv);
 *   tw_context* ctx;
 *   tw_context_open_mpi(MPI_COMM_WORLD, NULL, &ctx);   // collective over the communicator
 *   ... tw_pipeline_create(ctx, ...) as in tilewire.h ...
 *   tw_context_close(ctx);
 *   MPI_Finalize(); */
#ifndef TILEWIRE_TILEWIRE_MPI_H
#define TILEWIRE_TILEWIRE_MPI_H

#include <mpi.h>

#include "tilewire/tilewire.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Collective over `comm` (duplicated inside); `transport` as in
 * tw_context_open. */
TW_API tw_status tw_context_open_mpi(MPI_Comm comm, const char* transport, tw_context** out);

#ifdef __cplusplus
}
#endif

#endif /* TILEWIRE_TILEWIRE_MPI_H */
