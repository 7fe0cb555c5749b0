#!/usr/bin/env bash
# Installs the build tree to a prefix, then builds the consumer beside it
# twice, through find_package(tilewire) and through pkg-config, and runs
# each on two ranks with the installed tw-run (and the relay's consumer,
# and the model's, through their components); likewise the C example
# against the installed libtilewire_c.so, and the Python example through
# ctypes with it.
#   tests/consumer/run.sh BUILD_DIR WORK_DIR
set -euo pipefail
build=$(cd "$1" && pwd)
work=$2
here=$(cd "$(dirname "$0")" && pwd)
rm -rf "$work"
mkdir -p "$work"
prefix=$work/prefix
cmake --install "$build" --prefix "$prefix" > "$work/install.log"

# CMake: find_package(tilewire) from the prefix.
examples=$(cd "$here/../../examples" && pwd)
# With MPI installed: the MPI example through COMPONENTS mpi, under mpirun.
mpi=()
if [ -f "$prefix/lib/cmake/tilewire/tilewireMpiTargets.cmake" ] && command -v mpirun >/dev/null; then
  mpi=(-DTW_MPI_EXAMPLE="$examples/mpi_composite.cpp")
fi
# With the relay installed: a relay consumer through COMPONENTS relay.
relay=()
if [ -f "$prefix/lib/cmake/tilewire/tilewireRelayTargets.cmake" ]; then
  relay=(-DTW_RELAY_CONSUMER=ON)
fi
cmake -S "$here" -B "$work/cmake" -G Ninja -DCMAKE_PREFIX_PATH="$prefix" \
  -DTW_C_EXAMPLE="$examples/c/composite.c" -DTW_MODEL_CONSUMER=ON "${mpi[@]}" "${relay[@]}" \
  > "$work/cmake.log"
cmake --build "$work/cmake" > "$work/cmake-build.log"
"$prefix/bin/tw-run" -n 2 "$work/cmake/tw_consumer"
"$prefix/bin/tw-run" -n 2 "$work/cmake/tw_consumer_c"
"$work/cmake/tw_consumer_model"
if [ ${#relay[@]} -gt 0 ]; then
  "$prefix/bin/tw-run" -n 2 "$work/cmake/tw_consumer_relay"
fi
if [ ${#mpi[@]} -gt 0 ]; then
  "$here/../launchers/launch.sh" mpirun 4 "$work/cmake/tw_consumer_mpi"
fi

# pkg-config: the same program with the flags tilewire.pc gives.
export PKG_CONFIG_PATH="$prefix/lib/pkgconfig${PKG_CONFIG_PATH:+:$PKG_CONFIG_PATH}"
c++ -std=c++20 -O1 -o "$work/tw_consumer_pc" "$here/main.cpp" $(pkg-config --cflags --libs tilewire)
"$prefix/bin/tw-run" -n 2 "$work/tw_consumer_pc"
if [ ${#relay[@]} -gt 0 ]; then
  c++ -std=c++20 -O1 -o "$work/tw_consumer_relay_pc" "$here/relay_main.cpp" \
    $(pkg-config --cflags --libs tilewire-relay)
  "$prefix/bin/tw-run" -n 2 "$work/tw_consumer_relay_pc"
fi
cc -std=c99 -O1 -o "$work/tw_consumer_c_pc" "$examples/c/composite.c" $(pkg-config --cflags --libs tilewire-c)
LD_LIBRARY_PATH="$prefix/lib" "$prefix/bin/tw-run" -n 2 "$work/tw_consumer_c_pc"

# Python: ctypes and numpy with the installed library (Debian's python3).
TILEWIRE_C_LIB="$prefix/lib/libtilewire_c.so" "$prefix/bin/tw-run" -n 2 /usr/bin/python3 \
  "$examples/python/composite.py"
echo "consumers: find_package (C++, C, model${mpi:+, MPI}${relay:+, relay}) and pkg-config (C++, C${relay:+, relay}) builds and the Python example ran"
