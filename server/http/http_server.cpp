#include "http/http_server.hpp"

#include <httplib.h>
#include <netinet/tcp.h>

#include <memory>
#include <regex>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "api/problem.hpp"
#include "http/lifo_pool.hpp"
#include "log.hpp"

namespace smcsim::server {
namespace {

// The query pairs of a raw request target that are not name=value: "limit=abc=2" has a second
// '=', which httplib splits somewhere and a client meant otherwise ("=" in a value is %3D);
// "=5" has no name. Named by their text before the first '=' (percent-decoding is not needed
// to refuse them).
std::vector<std::string> malformed_query_pairs(const std::string& target) {
  std::vector<std::string> out;
  const std::size_t q = target.find('?');
  if (q == std::string::npos) return out;
  std::size_t at = q + 1;
  while (at <= target.size()) {
    std::size_t end = target.find('&', at);
    if (end == std::string::npos) end = target.size();
    const std::string_view pair(target.data() + at, end - at);
    const std::size_t eq = pair.find('=');
    if (!pair.empty() && (eq == 0 || (eq != std::string_view::npos &&
                                      pair.find('=', eq + 1) != std::string_view::npos))) {
      out.emplace_back(pair.substr(0, eq));
    }
    at = end + 1;
  }
  return out;
}

void write_response(const Response& from, httplib::Response& to) {
  to.status = from.status;
  for (const auto& [name, value] : from.headers) to.set_header(name.c_str(), value);
  if (from.stream) {
    // httplib calls the provider until it reports done; each piece goes out as one chunk, so
    // the memory held is one piece. A piece that fails aborts the connection: the client sees
    // a truncated transfer, never a body that looks complete.
    to.set_chunked_content_provider(
        from.content_type,
        [stream = from.stream](std::size_t, httplib::DataSink& sink) mutable {
          std::string piece;
          bool more = false;
          try {
            more = stream(piece);
          } catch (const std::exception& e) {
            log_line(std::string("streamed response aborted: ") + e.what());
            return false;
          }
          if (!piece.empty() && !sink.write(piece.data(), piece.size())) return false;
          if (!more) sink.done();
          return true;
        });
    return;
  }
  if (!from.content_type.empty()) to.set_content(from.body, from.content_type.c_str());
}

// httplib's connection queue, served by a LifoPool (http/lifo_pool.hpp) instead of its
// ThreadPool: connections that wait (api/live.cpp) make room for others without more of them
// running at once, and the threads woken are the warm ones.
class LifoTaskQueue : public httplib::TaskQueue {
 public:
  LifoTaskQueue(std::size_t active, std::size_t threads) : pool_(active, threads) {}
  void enqueue(std::function<void()> fn) override { pool_.enqueue(std::move(fn)); }
  void shutdown() override { pool_.shutdown(); }

 private:
  LifoPool pool_;
};

bool has_body_method(const std::string& method) {
  return method == "POST" || method == "PUT" || method == "PATCH";
}

}  // namespace

struct HttpServer::Impl {
  Config config;
  const Router& router;
  httplib::Server server;
  int port = 0;
  socket_t listen_socket = INVALID_SOCKET;  // the last socket httplib created to listen on

  Impl(const Config& c, const Router& r) : config(c), router(r) {}

  // Decides from the headers alone, before httplib reads any body.
  httplib::Server::HandlerResponse pre_route(const httplib::Request& req, httplib::Response& res) {
    const auto refuse = [&](int status, const std::string& detail) {
      write_response(problem_response(status, "", detail), res);
      res.set_header("Connection", "close");
      return httplib::Server::HandlerResponse::Handled;
    };
    if (req.has_header("Transfer-Encoding")) {
      return refuse(411, "chunked request bodies are not accepted: send Content-Length");
    }
    if (req.has_header("Content-Encoding")) {
      return refuse(415, "compressed request bodies are not accepted (Content-Encoding: " +
                             req.get_header_value("Content-Encoding") + ")");
    }
    const bool has_length = req.has_header("Content-Length");
    if (has_body_method(req.method) && !has_length) {
      return refuse(411, req.method + " needs a Content-Length header");
    }
    if (has_length) {
      const std::string text = req.get_header_value("Content-Length");
      const bool digits = !text.empty() && text.size() <= 18 &&
                          text.find_first_not_of("0123456789") == std::string::npos;
      if (!digits) return refuse(400, "Content-Length is not a valid length: '" + text + "'");
      if (std::stoull(text) > config.max_body) {
        return refuse(413, "request body of " + text + " bytes is above the limit of " +
                               std::to_string(config.max_body) + " bytes");
      }
    }
    return httplib::Server::HandlerResponse::Unhandled;
  }

  void handle(const httplib::Request& req, httplib::Response& res) {
    Request request;
    request.method = req.method;
    request.path = req.path;
    request.body = req.body;
    for (const auto& [name, value] : req.params) request.query.emplace(name, value);
    request.malformed_query = malformed_query_pairs(req.target);
    for (const auto& [name, value] : req.headers) request.headers[name] = value;
    // The service layer chooses the Content-Encoding (api/compression.hpp) and caches the
    // compressed bodies; httplib would compress every answer again, per request, whatever
    // Content-Encoding says. It decides from the request's Accept-Encoding alone, so hide that
    // from it. httplib's Request is its own non-const object, handed to us by const reference.
    const_cast<httplib::Request&>(req).headers.erase("Accept-Encoding");
    write_response(router.dispatch(std::move(request)), res);
  }
};

HttpServer::HttpServer(const Config& config, const Router& router)
    : impl_(std::make_unique<Impl>(config, router)) {
  httplib::Server& s = impl_->server;
  // httplib's default also sets SO_REUSEPORT, which lets a second smcsim bind the same port
  // and silently share its connections (and split jobs between two databases). Keep only
  // SO_REUSEADDR, so that a restart can rebind at once and a port in use is an error.
  // TCP_NODELAY (inherited by accepted sockets): httplib writes headers and body separately,
  // and Nagle plus delayed ACKs then stall each keep-alive response by ~40 ms.
  s.set_socket_options([this](socket_t sock) {
    int yes = 1;
    setsockopt(sock, SOL_SOCKET, SO_REUSEADDR, &yes, sizeof yes);
    setsockopt(sock, IPPROTO_TCP, TCP_NODELAY, &yes, sizeof yes);
    impl_->listen_socket = sock;
  });
  // httplib's default number of connections are served at a time, as with its own pool. A
  // request in ?wait= or an event stream holds its thread while it waits, but not one of
  // those places (LifoPool::Waiting): the pool may start a thread for each one the bounds
  // allow.
  const std::size_t active = CPPHTTPLIB_THREAD_POOL_COUNT;
  const std::size_t threads = active + config.max_waiters + config.max_event_streams;
  s.new_task_queue = [active, threads] { return new LifoTaskQueue(active, threads); };
  s.set_payload_max_length(config.max_body);
  s.set_read_timeout(10, 0);
  s.set_write_timeout(10, 0);
  s.set_keep_alive_timeout(5);
  s.set_keep_alive_max_count(100);
  // A kept-alive connection between its requests is idle in the pool: 8 clients that keep their
  // connections open must not hold every place for the keep-alive timeout. httplib calls the
  // logger once an answer is sent, and the pre-routing handler once the next request is read.
  s.set_logger([](const httplib::Request&, const httplib::Response&) { LifoPool::idle(); });
  s.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    LifoPool::resumed();
    return impl_->pre_route(req, res);
  });
  // Backstop only: the router already turns every exception into a response. Never echo
  // e.what() to the client.
  s.set_exception_handler(
      [](const httplib::Request& req, httplib::Response& res, std::exception_ptr) {
        log_line("unhandled exception in transport for " + req.method + " " + req.path);
        write_response(problem_response(500, "", "the server could not complete the request"), res);
      });
  const auto handler = [this](const httplib::Request& req, httplib::Response& res) {
    impl_->handle(req, res);
  };
  s.Get(".*", handler);
  s.Post(".*", handler);
  s.Put(".*", handler);
  s.Patch(".*", handler);
  s.Delete(".*", handler);
  s.Options(".*", handler);
}

HttpServer::~HttpServer() = default;

int HttpServer::bind() {
  Impl& i = *impl_;
  if (i.config.port == 0) {
    i.port = i.server.bind_to_any_port(i.config.host.c_str());
  } else {
    i.port = i.server.bind_to_port(i.config.host.c_str(), i.config.port) ? i.config.port : -1;
  }
  if (i.port <= 0) {
    throw std::runtime_error("cannot listen on " + i.config.host + ":" +
                             std::to_string(i.config.port));
  }
  // Debian's compiled httplib 0.11 listens with a backlog of 5: of a burst of connections
  // (64 clients that wait, opened at once) the kernel drops the SYNs past it, and the clients
  // retry them 1, 3, 7 s later. Listening again on the same socket only raises the backlog.
  if (i.listen_socket != INVALID_SOCKET) ::listen(i.listen_socket, SOMAXCONN);
  return i.port;
}

bool HttpServer::listen() {
  return impl_->server.listen_after_bind();
}

void HttpServer::stop() {
  impl_->server.stop();
}

int run_healthcheck(const std::string& url) {
  static const std::regex kUrl(R"(^(http://[^/]+)(/.*)?$)");
  std::smatch m;
  if (!std::regex_match(url, m, kUrl)) {
    log_line("healthcheck: expected a URL like http://127.0.0.1:8080/healthz, got '" + url + "'");
    return 1;
  }
  httplib::Client client(m[1].str());
  client.set_connection_timeout(2, 0);
  client.set_read_timeout(2, 0);
  const std::string path = m[2].matched ? m[2].str() : "/healthz";
  const auto res = client.Get(path.c_str());
  if (!res) {
    log_line("healthcheck: no answer from " + url);
    return 1;
  }
  return res->status >= 200 && res->status < 300 ? 0 : 1;
}

}  // namespace smcsim::server
