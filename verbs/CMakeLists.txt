# verbs/: the transport layer (tilewire::verbs).
tw_add_layer(verbs
  SOURCES src/status.cpp src/remote_buffer.cpp src/host.cpp src/uri.cpp src/endpoint.cpp
          src/completion_queue.cpp src/device.cpp src/probe.cpp src/shm_device.cpp
          src/shm_handshake.cpp src/shm_endpoint.cpp src/shm_completion_queue.cpp
          src/ibverbs_device.cpp src/ibverbs_completion_queue.cpp
          src/ibverbs_endpoint.cpp src/ibverbs_rails.cpp src/loopback_device.cpp src/bootstrap.cpp src/liveness.cpp src/launcher_root.cpp src/mesh.cpp src/rendezvous.cpp src/channel.cpp
          src/receive_pool.cpp
  PUBLIC_DEPS tilewire::core Threads::Threads
  PRIVATE_DEPS PkgConfig::IBVERBS)
# PMIx (libpmix-dev): the bootstrap root's address under mpirun and
# srun --mpi=pmix without TW_ROOT (verbs/src/launcher_root.cpp).
if(TW_WITH_PMIX)
  target_compile_definitions(tw_verbs PRIVATE TW_HAVE_PMIX)
  target_link_libraries(tw_verbs PRIVATE PkgConfig::PMIX)
endif()
