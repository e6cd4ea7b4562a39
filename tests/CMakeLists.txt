
# One executable per suite keeps link times low; gtest_discover_tests registers every TEST.
function(smcsim_add_suite name)
  cmake_parse_arguments(arg "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${arg_SOURCES})
  target_link_libraries(${name} PRIVATE ${arg_LIBS} GTest::gtest GTest::gmock GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/tests/common)
  smcsim_target_warnings(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 300)
endfunction()

if(SMCSIM_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(core)
  if(SMCSIM_BUILD_SERVER)
    # test_db(): the database a test runs on, SQLite or the Pg.* runs' PostgreSQL.
    find_package(SQLite3 REQUIRED)
    add_library(smcsim_test_db STATIC common/test_db.cpp)
    target_include_directories(smcsim_test_db PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/common)
    target_compile_features(smcsim_test_db PUBLIC cxx_std_20)
    target_link_libraries(smcsim_test_db PRIVATE SQLite::SQLite3)
    smcsim_target_warnings(smcsim_test_db)
    # --- PostgreSQL for the Pg.* tests ---
    # The fixture smcsim_pg: a throw-away cluster on a Unix socket in SMCSIM_PG_DIR (one per build
    # tree: build/debug and build/tsan never share one), started before the first Pg.* test and
    # removed after the last. SMCSIM_TEST_PG makes test_db() (tests/common/test_db.cpp) and the
    # contract test turn every --db path into a database of that cluster.
    string(SHA1 smcsim_build_hash "${CMAKE_BINARY_DIR}")
    string(SUBSTRING "${smcsim_build_hash}" 0 8 smcsim_build_hash)
    set(SMCSIM_PG_DIR /tmp/smcsim-pg-${smcsim_build_hash})
    set(SMCSIM_PG_PORT 5432)
    set(SMCSIM_PG_SCRIPT ${PROJECT_SOURCE_DIR}/tests/pg/pg_cluster.sh)
    add_test(NAME PgCluster.Start COMMAND ${SMCSIM_PG_SCRIPT} start ${SMCSIM_PG_DIR} ${SMCSIM_PG_PORT})
    add_test(NAME PgCluster.Stop COMMAND ${SMCSIM_PG_SCRIPT} stop ${SMCSIM_PG_DIR})
    set_tests_properties(PgCluster.Start PROPERTIES FIXTURES_SETUP smcsim_pg TIMEOUT 120)
    set_tests_properties(PgCluster.Stop PROPERTIES FIXTURES_CLEANUP smcsim_pg TIMEOUT 120)
    set(SMCSIM_PG_PROPERTIES ENVIRONMENT "SMCSIM_TEST_PG=${SMCSIM_PG_DIR}:${SMCSIM_PG_PORT}"
      FIXTURES_REQUIRED smcsim_pg)
    add_subdirectory(server)
    add_subdirectory(api)
    add_subdirectory(docker)
  endif()
endif()
if(SMCSIM_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(SMCSIM_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
