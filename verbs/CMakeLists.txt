# verbs/: three rooms, one target each, as Gloo keeps its rendezvous apart
# from its transport:
#   transport/  tilewire::verbs    Device, MemoryRegion, Endpoint, CompletionQueue;
#                                  the shm, ibverbs and two-rail backends
#   job/        tilewire::job      Bootstrap, Liveness, launchers, Rendezvous, Mesh
#   channel/    tilewire::channel  Channel, ChannelHub, ReceivePool: the
#                                  credit-flow protocol the stages and barriers use
# Each reaches only down: channel -> job -> transport. The loopback test
# transport lives with the tests (tests/loopback).
add_subdirectory(transport)
add_subdirectory(job)
add_subdirectory(channel)
