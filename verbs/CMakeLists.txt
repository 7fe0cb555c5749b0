# verbs/: the transport layer (tilewire::verbs).
tw_add_layer(verbs
  SOURCES src/error.cpp src/env.cpp src/uri.cpp src/endpoint.cpp src/device.cpp src/probe.cpp
          src/shm_device.cpp src/ibverbs_device.cpp src/bootstrap.cpp src/mesh.cpp src/channel.cpp
  PUBLIC_DEPS Threads::Threads
  PRIVATE_DEPS PkgConfig::IBVERBS)
