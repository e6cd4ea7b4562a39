# API tests: the real smcsim binary on a free loopback port, driven over sockets.
add_library(smcsim_api_harness STATIC harness.cpp)
target_include_directories(smcsim_api_harness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(smcsim_api_harness PRIVATE SMCSIM_BINARY="$<TARGET_FILE:smcsim>")
target_compile_features(smcsim_api_harness PUBLIC cxx_std_20)
smcsim_target_warnings(smcsim_api_harness)

smcsim_add_suite(smcsim_api_tests SOURCES health_test.cpp LIBS smcsim_api_harness)
target_compile_definitions(smcsim_api_tests PRIVATE SMCSIM_BINARY="$<TARGET_FILE:smcsim>")
add_dependencies(smcsim_api_tests smcsim)
