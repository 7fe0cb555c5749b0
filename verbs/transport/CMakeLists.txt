# verbs/transport/: the transport (tilewire::verbs): devices, memory
# regions, endpoints, completion queues; shm, ibverbs (rdma-core RC) and
# ibverbs:A+B (two rails).
tw_add_layer(verbs
  SOURCES src/status.cpp src/remote_buffer.cpp src/host.cpp src/uri.cpp src/endpoint.cpp
          src/completion_queue.cpp src/device.cpp src/probe.cpp src/shm_device.cpp
          src/shm_handshake.cpp src/shm_endpoint.cpp src/shm_completion_queue.cpp
          src/ibverbs_device.cpp src/ibverbs_completion_queue.cpp src/ibverbs_endpoint.cpp
          src/ibverbs_rails.cpp
  PUBLIC_DEPS tilewire::core Threads::Threads
  PRIVATE_DEPS PkgConfig::IBVERBS)
