# core/: errors, the clock and deadlines, the knob table, files written
# whole or not at all (tilewire::core).
# The ground floor: every other layer may use it; it uses nothing of tilewire.
tw_add_layer(core SOURCES src/error.cpp src/knobs.cpp src/atomic_file.cpp)
