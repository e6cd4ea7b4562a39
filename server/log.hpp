#pragma once

#include <string>

namespace smcsim::server {

/// One line to stderr with an RFC 3339 UTC timestamp; safe from any thread.
void log_line(const std::string& message);

/// Now as RFC 3339 UTC with milliseconds, e.g. "2026-12-12T18:54:44.123Z".
std::string now_rfc3339();

}  // namespace smcsim::server
