# Compiles through ccache where it is installed, so a rebuild of the same
# sources costs a cache look-up, also from a clone in another folder: the
# paths under the source tree are hashed relative to it (base_dir) and the
# build directory is not hashed (hash_dir), so CI's fresh clone hits what the
# working tree's builds stored. TW_CCACHE=OFF, or a launcher of your own in
# CMAKE_CXX_COMPILER_LAUNCHER, turns it off.
option(TW_CCACHE "Compile through ccache where it is installed" ON)
if(TW_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  find_program(TW_CCACHE_PROGRAM ccache)
  if(TW_CCACHE_PROGRAM)
    set(tw_launcher env CCACHE_BASEDIR=${PROJECT_SOURCE_DIR} CCACHE_NOHASHDIR=true
                    CCACHE_SLOPPINESS=pch_defines,time_macros,include_file_mtime,include_file_ctime
                    ${TW_CCACHE_PROGRAM})
    set(CMAKE_C_COMPILER_LAUNCHER ${tw_launcher})
    set(CMAKE_CXX_COMPILER_LAUNCHER ${tw_launcher})
    message(STATUS "Compiling through ${TW_CCACHE_PROGRAM} (TW_CCACHE=OFF to compile directly)")
  endif()
endif()
