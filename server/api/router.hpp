#pragma once

#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "api/http_types.hpp"

namespace smcsim::server {

using Handler = std::function<Response(const Request&)>;

/// Maps (method, path pattern) to handlers. Patterns are literal segments and "{name}"
/// captures: "/v1/jobs/{id}/trace". dispatch() is the one place where exceptions become HTTP
/// responses: ApiError -> its problem, smcsim::InputError -> 422 with its field path, anything
/// else -> a generic 500 that does not leak the message (it goes to `log` instead).
/// Throws ApiError 400 for a query parameter of `request` not in `accepted`, or given twice:
/// what Router applies to every route, and what a handler applies again where the parameters
/// that apply depend on the resource (a plot that has no log form takes no `scale`).
void reject_unknown_query(const Request& request, std::span<const std::string> accepted);

class Router {
 public:
  using Logger = std::function<void(const std::string&)>;
  /// Told of every dispatched request: method, route pattern (see route_of), status.
  using Observer = std::function<void(const std::string&, const std::string&, int)>;

  /// `query`: the query parameters the route takes. Any other, or one given twice, is refused
  /// with 400 before the handler runs, naming it and listing these (a misspelt parameter must
  /// not be silently ignored, as an unknown body field is not).
  void add(std::string method, std::string pattern, Handler handler,
           std::vector<std::string> query = {});
  /// The query parameters a route takes when they depend on its path (a plot kind without a
  /// log form takes no `scale`): `query_of` is called with the path parameters set, and the
  /// list it returns must outlive the call (a static one).
  using QueryOf = std::function<std::span<const std::string>(const Request&)>;
  void add(std::string method, std::string pattern, Handler handler, QueryOf query_of);
  [[nodiscard]] Response dispatch(Request request) const;
  void set_logger(Logger log) { log_ = std::move(log); }
  void set_observer(Observer observer) { observer_ = std::move(observer); }
  /// Applied to every response with the request's Accept-Encoding (api/compression.hpp).
  using Encoder = std::function<Response(const std::optional<std::string>&, Response)>;
  void set_encoder(Encoder encoder) { encoder_ = std::move(encoder); }
  /// Called with every request that matched a route, before its query is checked and its
  /// handler runs; it throws ApiError to refuse it (authentication of reads).
  using Guard = std::function<void(const Request&)>;
  void set_guard(Guard guard) { guard_ = std::move(guard); }

  /// The route pattern a path matches ("/v1/jobs/{id}"), or "unmatched": a metrics label of
  /// bounded cardinality.
  [[nodiscard]] std::string route_of(const std::string& path) const;

 private:
  struct Route {
    std::string method;
    std::string pattern;
    std::vector<std::string> segments;
    Handler handler;
    std::vector<std::string> query;
    QueryOf query_of;  // when set, instead of query
  };
  void add_route(Route route);  // fills in its segments
  [[nodiscard]] Response dispatch_unobserved(Request request) const;
  std::vector<Route> routes_;
  Logger log_;
  Observer observer_;
  Encoder encoder_;
  Guard guard_;
};

}  // namespace smcsim::server
