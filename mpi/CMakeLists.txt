# mpi/: a Bootstrap over an MPI communicator (tilewire::mpi), built where
# MPI is found; find_package(tilewire COMPONENTS mpi) in a consumer.
tw_add_layer(mpi
  SOURCES src/bootstrap.cpp
  PUBLIC_DEPS tilewire::job MPI::MPI_C
  EXPORT tilewireMpiTargets)
install(EXPORT tilewireMpiTargets NAMESPACE tilewire:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/tilewire)
# The C API only: the deprecated C++ bindings need another library.
target_compile_definitions(tw_mpi PUBLIC OMPI_SKIP_MPICXX MPICH_SKIP_MPICXX)
