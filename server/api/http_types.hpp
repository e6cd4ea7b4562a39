#pragma once

#include <functional>
#include <map>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace smcsim::server {

/// Case-insensitive ordering for HTTP header names.
struct HeaderLess {
  bool operator()(const std::string& a, const std::string& b) const;
};

/// An HTTP request as the handlers see it: no socket, no library type, so that every handler
/// can be called directly from a test.
struct Request {
  std::string method;
  std::string path;
  std::multimap<std::string, std::string> query;
  /// Names of query pairs whose raw text was not name=value (a second '=', or no name): the
  /// router refuses them rather than guess which part was meant.
  std::vector<std::string> malformed_query;
  std::map<std::string, std::string, HeaderLess> headers;
  std::string body;
  std::map<std::string, std::string> path_params;  ///< filled in by the router ("{id}")

  [[nodiscard]] std::optional<std::string> header(const std::string& name) const;
  [[nodiscard]] std::optional<std::string> query_param(const std::string& name) const;
  [[nodiscard]] const std::string& param(const std::string& name) const;
};

struct Response {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
  /// When set, the body is produced piece by piece after the handler returns (chunked
  /// transfer) instead of `body`: each call appends the next piece to `out` and returns false
  /// once the body is complete. An exception aborts the transfer.
  std::function<bool(std::string& out)> stream;

  Response& set_header(std::string name, std::string value) {
    headers.emplace_back(std::move(name), std::move(value));
    return *this;
  }
  [[nodiscard]] std::optional<std::string> header(const std::string& name) const;
};

}  // namespace smcsim::server
