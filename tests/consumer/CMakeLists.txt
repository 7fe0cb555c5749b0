# An out-of-tree consumer of the installed package (tests/consumer/run.sh
# builds it against an install prefix): what a renderer's build does.
cmake_minimum_required(VERSION 3.25)
project(tw_consumer LANGUAGES C CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(tilewire 0.1 REQUIRED)
add_executable(tw_consumer main.cpp)
target_link_libraries(tw_consumer PRIVATE tilewire::pipeline)

# The C interface: the C example, linked to the shared tilewire::c.
if(DEFINED TW_C_EXAMPLE)
  add_executable(tw_consumer_c ${TW_C_EXAMPLE})
  set_target_properties(tw_consumer_c PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON)
  target_link_libraries(tw_consumer_c PRIVATE tilewire::c)
endif()

# An MPI program: find_package(tilewire COMPONENTS mpi) and tilewire::mpi.
if(DEFINED TW_MPI_EXAMPLE)
  find_package(tilewire 0.1 REQUIRED COMPONENTS mpi)
  add_executable(tw_consumer_mpi ${TW_MPI_EXAMPLE})
  target_link_libraries(tw_consumer_mpi PRIVATE tilewire::mpi tilewire::pipeline)
endif()

# The relay: find_package(tilewire COMPONENTS relay) and tilewire::relay,
# where tilewire was built with it.
if(TW_RELAY_CONSUMER)
  find_package(tilewire 0.1 REQUIRED COMPONENTS relay)
  add_executable(tw_consumer_relay relay_main.cpp)
  target_link_libraries(tw_consumer_relay PRIVATE tilewire::relay)
endif()

# The frame-latency model as a library: COMPONENTS model.
if(TW_MODEL_CONSUMER)
  find_package(tilewire 0.1 REQUIRED COMPONENTS model)
  add_executable(tw_consumer_model model_main.cpp)
  target_link_libraries(tw_consumer_model PRIVATE tilewire::model)
endif()
