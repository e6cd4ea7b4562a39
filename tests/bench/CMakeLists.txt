find_package(benchmark REQUIRED)
add_executable(smcsim_bench core_bench.cpp)
target_link_libraries(smcsim_bench PRIVATE smcsim::core benchmark::benchmark benchmark::benchmark_main)
smcsim_target_warnings(smcsim_bench)
