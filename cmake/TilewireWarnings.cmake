# Warning flags and sanitizers shared by every tilewire target.
add_library(tw_build_flags INTERFACE)
target_compile_options(tw_build_flags INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wcast-align -Wformat=2 -Wimplicit-fallthrough
  $<$<COMPILE_LANGUAGE:CXX>:-Wnon-virtual-dtor -Wold-style-cast -Woverloaded-virtual>)
if(TW_WERROR)
  target_compile_options(tw_build_flags INTERFACE -Werror)
endif()
if(TW_SANITIZE)
  target_compile_options(tw_build_flags INTERFACE -fsanitize=${TW_SANITIZE} -fno-omit-frame-pointer
                                                  -fno-sanitize-recover=all)
  target_link_options(tw_build_flags INTERFACE -fsanitize=${TW_SANITIZE})
endif()
install(TARGETS tw_build_flags EXPORT tilewireTargets)

# tw_add_layer(<name> SOURCES ... DEPS ... [EXPORT set]): one layer library,
# tilewire::<name>, installed in the export set (default tilewireTargets).
function(tw_add_layer name)
  cmake_parse_arguments(ARG "" "EXPORT" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  if(NOT ARG_EXPORT)
    set(ARG_EXPORT tilewireTargets)
  endif()
  add_library(tw_${name} ${ARG_SOURCES})
  add_library(tilewire::${name} ALIAS tw_${name})
  set_target_properties(tw_${name} PROPERTIES EXPORT_NAME ${name} OUTPUT_NAME tilewire_${name})
  target_include_directories(tw_${name} PUBLIC
    $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(tw_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS} tw_build_flags)
  install(TARGETS tw_${name} EXPORT ${ARG_EXPORT})
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endfunction()

# tw_c_program(<target>): a C99 program of the C interface. Under clang's
# sanitizers the instrumented C++ library needs the C++ half of their
# runtime (UBSan's vptr checks) and libstdc++ beside it, which clang adds
# only when it links as C++; a C program links as C otherwise.
function(tw_c_program target)
  set_target_properties(${target} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
  if(TW_SANITIZE AND CMAKE_C_COMPILER_ID STREQUAL "Clang")
    set_target_properties(${target} PROPERTIES LINKER_LANGUAGE CXX)
  endif()
endfunction()
