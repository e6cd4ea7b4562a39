find_package(PkgConfig REQUIRED)
# Debian's libcpp-httplib-dev ships a compiled library with a pkg-config file, no CMake config.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)
# Design studies: ESA's pagmo 2 (Debian's libpagmo-dev) runs CMA-ES, PSO and NSGA-II.
find_package(Pagmo REQUIRED)
# Stored traces: zstd frames (Debian's libzstd-dev ships a pkg-config file).
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
# gzip'd responses (api/compression.cpp).
find_package(ZLIB REQUIRED)
# The PostgreSQL store (--db postgresql://...): libpq, Debian's libpq-dev.
find_package(PostgreSQL REQUIRED)

# The JSON documents under schemas/ are compiled in, so /openapi.json and /v1/schemas/{name}
# serve exactly what the repository holds; editing one reconfigures.
set(smcsim_schema_dir ${PROJECT_SOURCE_DIR}/schemas)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
  ${smcsim_schema_dir}/openapi.json ${smcsim_schema_dir}/job.schema.json
  ${smcsim_schema_dir}/bounds_request.schema.json ${smcsim_schema_dir}/problem.schema.json
  ${smcsim_schema_dir}/sweep.schema.json)
file(READ ${smcsim_schema_dir}/openapi.json SMCSIM_OPENAPI)
# The repository's document refers to the schema files beside it; the served one (at
# /openapi.json) to the routes that serve them.
foreach(schema job bounds_request problem sweep)
  string(REPLACE "\"$ref\": \"${schema}.schema.json" "\"$ref\": \"/v1/schemas/${schema}.schema.json"
         SMCSIM_OPENAPI "${SMCSIM_OPENAPI}")
endforeach()
file(READ ${smcsim_schema_dir}/job.schema.json SMCSIM_JOB_SCHEMA)
file(READ ${smcsim_schema_dir}/bounds_request.schema.json SMCSIM_BOUNDS_REQUEST_SCHEMA)
file(READ ${smcsim_schema_dir}/problem.schema.json SMCSIM_PROBLEM_SCHEMA)
file(READ ${smcsim_schema_dir}/sweep.schema.json SMCSIM_SWEEP_SCHEMA)
configure_file(schemas.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/schemas.cpp @ONLY)
# Long string literals are the point of this file.
set_source_files_properties(${CMAKE_CURRENT_BINARY_DIR}/schemas.cpp PROPERTIES
  COMPILE_OPTIONS "-Wno-overlength-strings")

# The git commit of the build (build_info.hpp), written by a script at every build rather than
# read once at configure time, so that a rebuilt binary names the tree it was built from.
set(SMCSIM_GIT_COMMIT "" CACHE STRING
  "The git commit the binary reports (GET /v1/version); empty: ask git at every build")
set(smcsim_build_info_cpp ${CMAKE_CURRENT_BINARY_DIR}/build_info.cpp)
add_custom_target(smcsim_build_info
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DOUTPUT=${smcsim_build_info_cpp}
          -DCOMMIT=${SMCSIM_GIT_COMMIT} -P ${CMAKE_CURRENT_SOURCE_DIR}/build_info.cmake
  BYPRODUCTS ${smcsim_build_info_cpp}
  VERBATIM)

# The SVG plots: core and the standard library only, so the benchmarks can link them alone.
add_library(smcsim_plots STATIC plots/animation.cpp plots/chart.cpp plots/plots.cpp plots/sweep_plots.cpp
  plots/ticks.cpp)
add_library(smcsim::plots ALIAS smcsim_plots)
target_include_directories(smcsim_plots PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(smcsim_plots PUBLIC smcsim::core)
smcsim_target_warnings(smcsim_plots)

# Everything but main() and the transport, so tests can drive handlers without a socket.
add_library(smcsim_service STATIC
  api/http_types.cpp
  api/api_common.cpp
  api/compression.cpp
  api/jobs_api.cpp
  api/live.cpp
  api/problem.cpp
  api/report.cpp
  api/resimulation_cache.cpp
  api/response_cache.cpp
  api/sweeps_api.cpp
  api/trace_answer.cpp
  api/trace_source.cpp
  api/router.cpp
  app.cpp
  config.cpp
  http/lifo_pool.cpp
  jobs/bounds_cache.cpp
  jobs/change_feed.cpp
  jobs/desired_cache.cpp
  jobs/job_runner.cpp
  jobs/job_spec.cpp
  jobs/path_key.cpp
  log.cpp
  metrics.cpp
  store/backup.cpp
  store/checkpointer.cpp
  store/pg.cpp
  store/pg_store.cpp
  store/pg_sweep_store.cpp
  store/sqlite_store.cpp
  store/sqlite_sweep_store.cpp
  store/store.cpp
  store/sqlite.cpp
  store/trace_codec.cpp
  sweeps/study.cpp
  sweeps/sweep_spec.cpp
  thread_priority.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/schemas.cpp
  ${smcsim_build_info_cpp}
)
add_dependencies(smcsim_service smcsim_build_info)
add_library(smcsim::service ALIAS smcsim_service)
target_include_directories(smcsim_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(smcsim_service PUBLIC smcsim::core smcsim::plots nlohmann_json::nlohmann_json
                                            SQLite::SQLite3 Threads::Threads)
target_link_libraries(smcsim_service PRIVATE Pagmo::pagmo PkgConfig::ZSTD ZLIB::ZLIB
                                             PostgreSQL::PostgreSQL)
# pagmo's algorithms hold dynamic Eigen matrices that libpagmo allocates and our inline code
# frees. Under AddressSanitizer Eigen would switch to its own aligned allocator, which cannot
# free what libpagmo's plain malloc gave (glibc's and ASan's malloc align to 16 bytes, all
# that Eigen's default alignment asks for).
set_source_files_properties(sweeps/study.cpp PROPERTIES COMPILE_DEFINITIONS
  EIGEN_MALLOC_ALREADY_ALIGNED=1)
target_compile_definitions(smcsim_service PUBLIC SMCSIM_VERSION="${PROJECT_VERSION}")
smcsim_target_warnings(smcsim_service)

# The only translation units that include httplib.h.
add_library(smcsim_http STATIC http/http_server.cpp)
add_library(smcsim::http ALIAS smcsim_http)
target_link_libraries(smcsim_http PUBLIC smcsim::service PRIVATE PkgConfig::HTTPLIB)
smcsim_target_warnings(smcsim_http)

add_executable(smcsim main.cpp)
target_link_libraries(smcsim PRIVATE smcsim::http smcsim::service)
smcsim_target_warnings(smcsim)
install(TARGETS smcsim RUNTIME DESTINATION bin)
