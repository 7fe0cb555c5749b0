# capi/: the C interface (tilewire/tilewire.h), a shared library so that C,
# Fortran and Python's ctypes load it: libtilewire_c.so (tilewire::c). It
# exports the tw_* functions alone; the C++ layers are linked in, hidden.
add_library(tilewire_c SHARED src/tilewire_c.cpp)
add_library(tilewire::c ALIAS tilewire_c)
set_target_properties(tilewire_c PROPERTIES EXPORT_NAME c C_VISIBILITY_PRESET hidden
                      CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON
                      VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
target_include_directories(tilewire_c PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(tilewire_c PRIVATE tilewire::pipeline tw_build_flags)
target_link_options(tilewire_c PRIVATE "LINKER:--exclude-libs,ALL")
install(TARGETS tilewire_c EXPORT tilewireTargets)
install(FILES include/tilewire/tilewire.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tilewire)
# With MPI: tw_context_open_mpi (tilewire/tilewire_mpi.h) in the same library.
if(TARGET tilewire::mpi)
  target_sources(tilewire_c PRIVATE src/tilewire_c_mpi.cpp)
  target_link_libraries(tilewire_c PRIVATE tilewire::mpi)
  install(FILES include/tilewire/tilewire_mpi.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tilewire)
endif()
