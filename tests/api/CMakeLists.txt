# API tests: the real smcsim binary on a free loopback port, driven over sockets.
find_package(nlohmann_json 3.10 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(ZLIB REQUIRED)
add_library(smcsim_api_harness STATIC harness.cpp)
target_include_directories(smcsim_api_harness PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
  ${PROJECT_SOURCE_DIR}/tests/common)
target_compile_definitions(smcsim_api_harness PUBLIC SMCSIM_BINARY="$<TARGET_FILE:smcsim>")
target_compile_features(smcsim_api_harness PUBLIC cxx_std_20)
target_link_libraries(smcsim_api_harness PUBLIC GTest::gtest nlohmann_json::nlohmann_json
  smcsim_test_db)
smcsim_target_warnings(smcsim_api_harness)

smcsim_add_suite(smcsim_api_tests
  SOURCES health_test.cpp jobs_test.cpp lifecycle_test.cpp plots_api_test.cpp readme_test.cpp
          report_test.cpp hostile_test.cpp sweeps_test.cpp study_test.cpp disk_full_test.cpp
          nginx_test.cpp backup_cli_test.cpp retention_test.cpp trace_api_test.cpp
          soak_test.cpp live_test.cpp python_client_test.cpp pg_faults_test.cpp
          schema_corpus_test.cpp measured_loop_test.cpp strict_input_test.cpp
  LIBS smcsim_api_harness SQLite::SQLite3 ZLIB::ZLIB)
add_dependencies(smcsim_api_tests smcsim)
target_compile_definitions(smcsim_api_tests PRIVATE
  SMCSIM_SCHEMA_CORPUS="${PROJECT_SOURCE_DIR}/tests/schema/corpus.json"
  SMCSIM_README="${PROJECT_SOURCE_DIR}/README.md"
  SMCSIM_PYTHON_EXAMPLE="${PROJECT_SOURCE_DIR}/examples/python/worked_example.py"
  SMCSIM_NGINX_CONF="${PROJECT_SOURCE_DIR}/docker/nginx.conf"
  SMCSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  SMCSIM_PG_SCRIPT="${SMCSIM_PG_SCRIPT}")

# --- the same API suite against PostgreSQL (Pg.*) ----------------------------------------------
# The fixture smcsim_pg and SMCSIM_PG_PROPERTIES: tests/CMakeLists.txt.
# Left out of Pg.*, being about SQLite itself:
#   BackupCli.*  `smcsim backup` is SQLite's online backup API;
#   DiskFull.*, TraceRetention.AFullDatabaseEvicts...  --max-db-mb is SQLite's max_page_count;
#   TraceRetention.{EvictedTraces...,AStoredTraceThatDoesNotDecode...}  edit the database file
#     with the sqlite3 API (so all of TraceRetention is out);
#   Health.CreatesTheDatabaseDirectory  checks that the SQLite file was created.
#   PostgresFaults.*, PostgresCluster.*  on PostgreSQL already, a cluster of their own.
# And, for CI's time only: TraceApi.StreamingAMillionSample... (1e6 samples, sixteen downloads
# at once; the store's part, a 100 kB block a query, is what Pg.TraceApi's other tests read).
# It passed on PostgreSQL: 622 s alone, 555 s beside the rest, against 280-460 s on SQLite; run
# it with ctest -R Pg.TraceApi after `cmake -DSMCSIM_PG_ALL=ON`.
option(SMCSIM_PG_ALL "Run the 1e6-sample streaming test on PostgreSQL too" OFF)
set(SMCSIM_PG_EXCLUDED BackupCli.* DiskFull.* TraceRetention.* Health.CreatesTheDatabaseDirectory
  PostgresFaults.* PostgresCluster.*)
if(NOT SMCSIM_PG_ALL)
  list(APPEND SMCSIM_PG_EXCLUDED TraceApi.StreamingAMillionSampleTraceKeepsTheServersMemoryBounded)
endif()
list(JOIN SMCSIM_PG_EXCLUDED ":" smcsim_pg_filter)
# A second discovery of the same target: GoogleTest.cmake (3.25) numbers each call's files
# (smcsim_api_tests[2]_tests.cmake), so both sets of tests are registered. Before the
# TEST_INCLUDE_FILES entry below, which sets properties of Pg.* tests too.
gtest_discover_tests(smcsim_api_tests TEST_PREFIX Pg. TEST_FILTER "-${smcsim_pg_filter}"
  TEST_LIST smcsim_api_tests_PG_TESTS DISCOVERY_TIMEOUT 60
  PROPERTIES ${SMCSIM_PG_PROPERTIES} TIMEOUT 300)

# The same corpus against the JSON Schemas, with Debian's python3-jsonschema (not a pyenv or
# virtualenv python that may lack it).
find_program(SMCSIM_DEBIAN_PYTHON python3 PATHS /usr/bin NO_DEFAULT_PATH REQUIRED)
add_test(NAME SchemaCorpus.JsonSchemaAgreesOnEveryCase
  COMMAND ${SMCSIM_DEBIAN_PYTHON} ${PROJECT_SOURCE_DIR}/tests/schema/check_corpus.py
          ${PROJECT_SOURCE_DIR}/schemas ${PROJECT_SOURCE_DIR}/tests/schema/corpus.json)

# examples/python/smcsim_client.py without a server (tables with and without pandas, the event
# parser, errors, the 503 retry); PythonClient.TheWorkedExampleRunsAgainstALiveServer runs it
# against one.
add_test(NAME PythonClient.UnitTests
  COMMAND ${SMCSIM_DEBIAN_PYTHON} ${PROJECT_SOURCE_DIR}/examples/python/test_smcsim_client.py)

# The black-box contract test (tests/contract/contract_test.py, also `make api-test URL=...`):
# every operation of schemas/openapi.json against the real binary, and the same exchanges
# checked against tampered copies of the document, which must fail.
add_test(NAME Contract.EveryOperationAnswersAsTheDocumentDeclares
  COMMAND ${SMCSIM_DEBIAN_PYTHON} ${PROJECT_SOURCE_DIR}/tests/contract/contract_test.py
          --binary $<TARGET_FILE:smcsim>)
# With --token-reads on: the same exchanges, the token on every request.
add_test(NAME Contract.EveryOperationAnswersWithTokenReads
  COMMAND ${SMCSIM_DEBIAN_PYTHON} ${PROJECT_SOURCE_DIR}/tests/contract/contract_test.py
          --binary $<TARGET_FILE:smcsim> --token-reads)
add_test(NAME Contract.ATamperedDocumentIsCaught
  COMMAND ${SMCSIM_DEBIAN_PYTHON} ${PROJECT_SOURCE_DIR}/tests/contract/contract_test.py
          --self-test --binary $<TARGET_FILE:smcsim>)
# On PostgreSQL: with SMCSIM_TEST_PG the contract test creates a database in the cluster.
add_test(NAME Pg.Contract.EveryOperationAnswersAsTheDocumentDeclares
  COMMAND ${SMCSIM_DEBIAN_PYTHON} ${PROJECT_SOURCE_DIR}/tests/contract/contract_test.py
          --binary $<TARGET_FILE:smcsim>)
set_tests_properties(Contract.EveryOperationAnswersAsTheDocumentDeclares
  Contract.EveryOperationAnswersWithTokenReads
  Contract.ATamperedDocumentIsCaught PROPERTIES TIMEOUT 300)
set_tests_properties(Pg.Contract.EveryOperationAnswersAsTheDocumentDeclares
  PROPERTIES ${SMCSIM_PG_PROPERTIES} TIMEOUT 300)

# The 1e6-sample streaming test decodes the trace about twenty times: in the Debug sanitizer
# build each decode takes 15-25 s of a core, so it needs more than the suites' 300 s when the
# two cores are shared. Read after the discovered tests (TEST_INCLUDE_FILES runs in order).
# The 150,001-sample window test shares the cores with it when ctest runs both at once.
set(SMCSIM_TRACE_STREAMING_TESTS TraceApi.StreamingAMillionSampleTraceKeepsTheServersMemoryBounded
  TraceApi.AWindowAndADecimationOfAStreamedTraceSelectTheSamplesAsked)
list(TRANSFORM SMCSIM_TRACE_STREAMING_TESTS PREPEND Pg. OUTPUT_VARIABLE smcsim_pg_streaming)
list(APPEND SMCSIM_TRACE_STREAMING_TESTS ${smcsim_pg_streaming})
# The longest tests start first (ctest runs the highest COST first): a fresh clone has no
# CTestTimeCost data, and one 5-minute test started last would run alone at the end. Seconds
# as measured in the ASan build (build/debug/Testing/Temporary/CTestCostData.txt). Each is set
# on its Pg.* twin too; ctest ignores the name of a test that is left out there.
set(smcsim_costs "")
foreach(entry TraceApi.StreamingAMillionSampleTraceKeepsTheServersMemoryBounded=280
    Soak.TenThousandJobsLevelOffInMemoryAndLeakNothing=95
    CrashLoop.TwentyKillsDuringTwoHundredPostsLoseAndDuplicateNothing=65
    BackupCli.CopiesTakenUnderLoadOpenPassTheCheckAndServeEveryJobTheyHold=61
    TraceRetention.EvictedTracesAreSimulatedAgainAndServedAsTheyWereStored=45
    Hostile.MalformedHttpIsAnsweredOrClosedNeverFatal=36
    StudiesDeterminism.OneAndTwoWorkersAndAKill9ResumeGiveTheSameStudy=26
    TraceApi.AWindowAndADecimationOfAStreamedTraceSelectTheSamplesAsked=18)
  string(REPLACE "=" ";" pair "${entry}")
  list(GET pair 0 name)
  list(GET pair 1 cost)
  string(APPEND smcsim_costs "set_tests_properties(${name} Pg.${name} PROPERTIES COST ${cost})\n")
endforeach()
# The two 1e6-sample streaming tests (SQLite's and, with SMCSIM_PG_ALL, PostgreSQL's) one at a
# time: run together on two cores, each took 640-680 s instead of 280 and the PostgreSQL one's
# downloads timed out.
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/trace_api_timeout.cmake
  "set_tests_properties(${SMCSIM_TRACE_STREAMING_TESTS} PROPERTIES TIMEOUT 900)\n${smcsim_costs}"
  "set_tests_properties(TraceApi.StreamingAMillionSampleTraceKeepsTheServersMemoryBounded "
  "Pg.TraceApi.StreamingAMillionSampleTraceKeepsTheServersMemoryBounded PROPERTIES "
  "RESOURCE_LOCK smcsim_million_sample_trace)\n")
set_property(DIRECTORY APPEND PROPERTY TEST_INCLUDE_FILES
  ${CMAKE_CURRENT_BINARY_DIR}/trace_api_timeout.cmake)
