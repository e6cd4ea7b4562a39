smcsim_add_suite(smcsim_server_tests
  SOURCES
    config_test.cpp
    router_test.cpp
  LIBS smcsim::service)
