# examples/: small programs that link tilewire as a user would.
add_executable(tile_stream tile_stream.cpp)
target_link_libraries(tile_stream PRIVATE tilewire::channel tilewire::compositor tw_build_flags)

add_executable(composite_image composite_image.cpp)
target_link_libraries(composite_image PRIVATE tilewire::pipeline tw_build_flags)

# User-defined operators (README, "Custom operators").
add_executable(custom_operators custom_operators.cpp)
target_link_libraries(custom_operators PRIVATE tilewire::pipeline tw_build_flags)

# The C interface from C (README, "Use from C").
add_executable(composite_c c/composite.c)
tw_c_program(composite_c)
target_link_libraries(composite_c PRIVATE tilewire::c tw_build_flags)

# The C interface from Fortran through ISO_C_BINDING (README, "Use from
# Fortran"), where a Fortran compiler is installed.
# Not under clang's sanitizers: gfortran would link GCC's sanitizer runtime
# against a library instrumented for clang's (the GCC builds run it).
include(CheckLanguage)
check_language(Fortran)
if(CMAKE_Fortran_COMPILER AND NOT (TW_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "Clang"))
  enable_language(Fortran)
  add_executable(composite_fortran fortran/composite.f90)
  target_link_libraries(composite_fortran PRIVATE tilewire::c)
  set_target_properties(composite_fortran PROPERTIES LINKER_LANGUAGE Fortran)
  # The sanitizers' runtime must be linked into the program itself (the C
  # library is instrumented); the C++ warning flags do not apply to Fortran.
  if(TW_SANITIZE)
    target_compile_options(composite_fortran PRIVATE -fsanitize=${TW_SANITIZE} -fno-omit-frame-pointer)
    target_link_options(composite_fortran PRIVATE -fsanitize=${TW_SANITIZE})
  endif()
endif()

# tilewire inside an MPI program: a Bootstrap over a communicator
# (README, "Use from an MPI program").
if(TARGET tilewire::mpi)
  add_executable(mpi_composite mpi_composite.cpp)
  target_link_libraries(mpi_composite PRIVATE tilewire::mpi tilewire::pipeline tw_build_flags)
endif()
