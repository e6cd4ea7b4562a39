# libFuzzer targets (clang): `make fuzz` builds them with ASan + UBSan and runs each for
# FUZZ_SECONDS from the seed corpus under tests/fuzz/corpus/<name>.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "SMCSIM_BUILD_FUZZERS needs clang (CMAKE_CXX_COMPILER=clang++)")
endif()
foreach(name job_spec sweep_spec query trace_decode)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE smcsim::service)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  smcsim_target_warnings(fuzz_${name})
endforeach()
