find_package(PkgConfig REQUIRED)
# Debian's libcpp-httplib-dev ships a compiled library with a pkg-config file, no CMake config.
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Threads REQUIRED)

# Everything but main() and the transport, so tests can drive handlers without a socket.
add_library(smcsim_service STATIC
  api/http_types.cpp
  api/problem.cpp
  api/router.cpp
  app.cpp
  config.cpp
  log.cpp
  store/sqlite.cpp
)
add_library(smcsim::service ALIAS smcsim_service)
target_include_directories(smcsim_service PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(smcsim_service PUBLIC smcsim::core nlohmann_json::nlohmann_json
                                            SQLite::SQLite3 Threads::Threads)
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
