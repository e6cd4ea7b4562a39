#pragma once
// What built this binary: GET /v1/version, every job's `software`, `smcsim --version`.

#include <string_view>

namespace smcsim::server {

/// The version of this build: CMake's project version ("0.1.0", SMCSIM_VERSION).
constexpr std::string_view software_version() {
  return SMCSIM_VERSION;
}

/// The git commit this binary was built from: 40 hex digits, with "-dirty" appended when
/// tracked files had uncommitted changes; the SMCSIM_GIT_COMMIT given to CMake when set (the
/// Docker build, which has no repository); "unknown" without either. Read at every build
/// (server/build_info.cmake), not only when CMake configures.
std::string_view software_commit();

}  // namespace smcsim::server
