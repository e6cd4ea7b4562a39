cmake_minimum_required(VERSION 3.25)
project(smcsim VERSION 0.1.0 DESCRIPTION "Sliding-mode control simulation server" LANGUAGES CXX)

if(PROJECT_IS_TOP_LEVEL)
  set(smcsim_top_level ON)
else()
  set(smcsim_top_level OFF)
endif()

option(SMCSIM_BUILD_SERVER "Build the smcsim HTTP server" ON)
option(SMCSIM_BUILD_TESTS "Build the GoogleTest suites" ${smcsim_top_level})
option(SMCSIM_BUILD_BENCHMARKS "Build the Google Benchmark executable smcsim_bench" OFF)
set(SMCSIM_SANITIZE "" CACHE STRING "Sanitizers for every target, e.g. address,undefined or thread")
option(SMCSIM_WERROR "Treat warnings on smcsim's own targets as errors" ON)
option(SMCSIM_BUILD_FUZZERS "Build the libFuzzer targets in tests/fuzz (needs clang)" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_program(SMCSIM_CCACHE ccache)
if(SMCSIM_CCACHE)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${SMCSIM_CCACHE})
endif()

# Sanitizers apply to everything we compile and link, so that instrumented and
# uninstrumented code never mix inside one of our executables.
if(SMCSIM_SANITIZE)
  add_compile_options(-fsanitize=${SMCSIM_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${SMCSIM_SANITIZE})
  # A sanitized Debug build is the test build: -O1, as ASan's and TSan's documentation advise
  # for usable speed (the ASan suite, 570 tests on two cores: 483 s against 1,284-1,437 s at
  # -O0, for 37 % more compile time). -g and the assertions stay.
  add_compile_options($<$<CONFIG:Debug>:-O1>)
endif()
# Coverage instrumentation for libFuzzer in every library the fuzz targets link.
if(SMCSIM_BUILD_FUZZERS)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

# Warnings for smcsim's own targets only: third-party headers are included as SYSTEM.
function(smcsim_target_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
                                           -Wsign-conversion -Wnon-virtual-dtor -Wold-style-cast)
  if(SMCSIM_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  # GCC 12 reports false -Wrestrict overlaps inside std::string concatenation at -O2/-O3
  # (GCC bug 105329, fixed in 13): not a finding in our code.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_GREATER_EQUAL 12
     AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  # With the sanitizers' instrumentation at -O1, GCC 12 reports -Wmaybe-uninitialized inside
  # libstdc++'s std::function (std::regex's state, in store.cpp): a false positive. The Release
  # build (make run, the Docker image) keeps the warning as an error for our code.
  if(SMCSIM_SANITIZE AND CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    target_compile_options(${target} PRIVATE -Wno-maybe-uninitialized)
  endif()
endfunction()

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

add_subdirectory(core)
if(SMCSIM_BUILD_SERVER)
  add_subdirectory(server)
endif()
if(SMCSIM_BUILD_TESTS OR SMCSIM_BUILD_BENCHMARKS OR SMCSIM_BUILD_FUZZERS)
  enable_testing()
  add_subdirectory(tests)
endif()
