#pragma once
// The real smcsim binary on a free loopback port, and a minimal HTTP/1.1 client over a socket,
// for API tests. Everything waits with deadlines, never with fixed sleeps.
#include <sys/types.h>

#include <chrono>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "temp_dir.hpp"
#include "test_db.hpp"

namespace smcsim::testing {

struct HttpResponse {
  int status = 0;
  std::map<std::string, std::string> headers;  ///< names lower-cased
  std::string body;

  [[nodiscard]] std::string header(const std::string& lower_name) const;
};

/// One request on a fresh connection to 127.0.0.1:port ("Connection: close").
/// A connected TCP socket to 127.0.0.1:port (the caller closes it); throws when refused.
int connect_loopback(int port);

HttpResponse http(int port, const std::string& method, const std::string& target,
                  const std::string& body = "",
                  const std::map<std::string, std::string>& headers = {});

/// An HTTP/1.1 response as read from the socket (status line, headers, body; a chunked body
/// decoded). Throws when it is not one.
HttpResponse parse_response(const std::string& raw);

/// Sends raw bytes and returns everything the server answers until it closes (or the timeout).
std::string http_raw(int port, const std::string& bytes,
                     std::chrono::milliseconds timeout = std::chrono::seconds(10));

/// The smcsim executable started with `--host 127.0.0.1 --port 0` plus `args` (every `--db`
/// through test_db); the constructor returns once the server has printed the port it listens on.
class ServerProcess {
 public:
  explicit ServerProcess(std::vector<std::string> args,
                         std::map<std::string, std::string> env = {});
  ~ServerProcess();  ///< SIGTERM, then SIGKILL if it has not exited within 30 s
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  [[nodiscard]] int port() const { return port_; }
  [[nodiscard]] pid_t pid() const { return pid_; }
  /// Sends `signal` and waits for the exit; returns the exit status (128 + signal if killed).
  int stop(int signal);
  /// Everything written to stderr so far (the server's log).
  [[nodiscard]] std::string log() const;

 private:
  pid_t pid_ = -1;
  int port_ = 0;
  int exit_status_ = -1;
  std::string log_path_;
};

/// Polls `done` until it returns true or `deadline` passes; returns its last value.
bool wait_until(const std::function<bool()>& done,
                std::chrono::milliseconds deadline = std::chrono::seconds(60));

}  // namespace smcsim::testing
