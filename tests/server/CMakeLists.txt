smcsim_add_suite(smcsim_server_tests
  SOURCES
    animation_test.cpp
    app_test.cpp
    backup_test.cpp
    bounds_cache_test.cpp
    change_feed_test.cpp
    chart_test.cpp
    checkpointer_test.cpp
    config_test.cpp
    desired_cache_test.cpp
    job_spec_test.cpp
    job_store_test.cpp
    lifo_pool_test.cpp
    plots_test.cpp
    resimulation_cache_test.cpp
    response_cache_test.cpp
    router_test.cpp
    study_test.cpp
    sweep_plots_test.cpp
    store_contract_test.cpp
    strict_json_test.cpp
    sweep_spec_test.cpp
    ticks_test.cpp
    trace_codec_test.cpp
  LIBS smcsim::service smcsim_test_db)
target_compile_definitions(smcsim_server_tests PRIVATE
  SMCSIM_SCHEMA_CORPUS="${PROJECT_SOURCE_DIR}/tests/schema/corpus.json")

# The store's contract once more on PostgreSQL (the fixture smcsim_pg, tests/CMakeLists.txt).
gtest_discover_tests(smcsim_server_tests TEST_PREFIX Pg. TEST_FILTER "StoreContract.*"
  TEST_LIST smcsim_server_tests_PG_TESTS DISCOVERY_TIMEOUT 60
  PROPERTIES ${SMCSIM_PG_PROPERTIES} TIMEOUT 300)
