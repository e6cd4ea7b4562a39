#pragma once

#include <memory>
#include <string>

#include "api/router.hpp"
#include "config.hpp"

namespace smcsim::server {

/// The HTTP transport: the only code that sees cpp-httplib. Every request is converted to a
/// plain Request, given to the Router, and its Response written back. Before a body is read it
/// refuses chunked or length-less bodies (411), bodies above --max-body (413) and compressed
/// request bodies (415). Its connections are served by a LifoPool (http/lifo_pool.hpp): httplib's
/// default number at work at a time, and up to --max-waiters + --max-event-streams threads more
/// for the requests that wait (api/live.hpp).
class HttpServer {
 public:
  HttpServer(const Config& config, const Router& router);
  ~HttpServer();
  HttpServer(const HttpServer&) = delete;
  HttpServer& operator=(const HttpServer&) = delete;

  /// Binds host:port (port 0: any free port); returns the bound port. Throws on failure.
  int bind();
  /// Serves until stop(); returns false if the listener failed.
  bool listen();
  /// Thread-safe; makes listen() return.
  void stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// GET `url` (http://host:port/path) with a 2 s timeout; 0 if it answers 2xx, 1 otherwise.
int run_healthcheck(const std::string& url);

}  // namespace smcsim::server
