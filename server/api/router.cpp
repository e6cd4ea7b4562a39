#include "api/router.hpp"

#include <algorithm>
#include <exception>
#include <optional>
#include <set>

#include "api/problem.hpp"
#include "smcsim/errors.hpp"
#include "store/sqlite.hpp"

namespace smcsim::server {
namespace {

std::vector<std::string> split_path(const std::string& path) {
  std::vector<std::string> parts;
  std::size_t start = 1;
  while (start <= path.size()) {
    const std::size_t slash = path.find('/', start);
    const std::size_t end = slash == std::string::npos ? path.size() : slash;
    parts.push_back(path.substr(start, end - start));
    if (slash == std::string::npos) break;
    start = slash + 1;
  }
  return parts;
}

std::optional<std::map<std::string, std::string>> match(const std::vector<std::string>& pattern,
                                                        const std::vector<std::string>& path) {
  if (pattern.size() != path.size()) return std::nullopt;
  std::map<std::string, std::string> params;
  for (std::size_t i = 0; i < pattern.size(); ++i) {
    const std::string& p = pattern[i];
    if (p.size() > 2 && p.front() == '{' && p.back() == '}') {
      if (path[i].empty()) return std::nullopt;
      params[p.substr(1, p.size() - 2)] = path[i];
    } else if (p != path[i]) {
      return std::nullopt;
    }
  }
  return params;
}

}  // namespace

void reject_unknown_query(const Request& request, std::span<const std::string> accepted) {
  std::string names;
  for (const std::string& n : accepted) names += (names.empty() ? "" : ", ") + n;
  const std::string takes =
      names.empty() ? "this resource takes no query parameters" : "accepted: " + names;
  std::vector<FieldError> errors;
  std::set<std::string> seen;
  for (const std::string& name : request.malformed_query) {
    errors.push_back({"/" + name, "is not name=value: a second '=' (write %3D in a value) or "
                                  "no name"});
  }
  for (const auto& [name, value] : request.query) {
    if (std::find(accepted.begin(), accepted.end(), name) == accepted.end()) {
      errors.push_back({"/" + name, "unknown query parameter (" + takes + ")"});
    } else if (!seen.insert(name).second) {
      errors.push_back({"/" + name, "given more than once"});
    }
  }
  if (errors.empty()) return;
  const std::string detail =
      errors.size() == 1 ? "query parameter '" + errors[0].path.substr(1) + "': " + errors[0].message
                         : std::to_string(errors.size()) + " query parameters are refused (" +
                               takes + "; see errors)";
  throw ApiError(400, "", detail, std::move(errors));
}

void Router::add(std::string method, std::string pattern, Handler handler,
                 std::vector<std::string> query) {
  add_route({std::move(method), std::move(pattern), {}, std::move(handler), std::move(query), {}});
}

void Router::add(std::string method, std::string pattern, Handler handler, QueryOf query_of) {
  add_route(
      {std::move(method), std::move(pattern), {}, std::move(handler), {}, std::move(query_of)});
}

void Router::add_route(Route route) {
  route.segments = split_path(route.pattern);
  routes_.push_back(std::move(route));
}

std::string Router::route_of(const std::string& path) const {
  const std::vector<std::string> parts = split_path(path);
  for (const Route& r : routes_) {
    if (match(r.segments, parts)) return r.pattern;
  }
  return "unmatched";
}

Response Router::dispatch(Request request) const {
  const std::optional<std::string> accept_encoding = request.header("Accept-Encoding");
  const std::string method = request.method;
  const std::string route = observer_ ? route_of(request.path) : std::string();
  Response response = dispatch_unobserved(std::move(request));
  if (observer_) observer_(method, route, response.status);
  if (encoder_) response = encoder_(accept_encoding, std::move(response));
  return response;
}

Response Router::dispatch_unobserved(Request request) const {
  const std::vector<std::string> parts = split_path(request.path);
  std::set<std::string> allowed;
  const std::string method = request.method == "HEAD" ? "GET" : request.method;
  try {
    for (const Route& r : routes_) {
      auto params = match(r.segments, parts);
      if (!params) continue;
      if (r.method != method) {
        allowed.insert(r.method);
        continue;
      }
      request.path_params = std::move(*params);
      if (guard_) guard_(request);
      reject_unknown_query(request, r.query_of ? r.query_of(request)
                                               : std::span<const std::string>(r.query));
      return r.handler(request);
    }
    if (!allowed.empty()) {
      std::string allow;
      for (const std::string& m : allowed) allow += (allow.empty() ? "" : ", ") + m;
      if (allowed.count("GET")) allow += ", HEAD";
      throw ApiError(405, "", request.method + " is not allowed on " + request.path)
          .with_header("Allow", allow);
    }
    throw ApiError(404, "", "no resource at " + request.path);
  } catch (const ApiError& e) {
    return problem_response(e);
  } catch (const smcsim::InputError& e) {
    const std::string where = e.path().empty() ? "" : e.path() + ": ";
    return problem_response(422, "", where + e.what(), {{e.path(), e.what()}});
  } catch (const StoreError& e) {
    if (log_) log_("store error on " + request.method + " " + request.path + ": " + e.what());
    if (e.full()) {
      return problem_response(507, "",
                              "the database is full (disk or --max-db-mb): delete finished jobs "
                              "or sweeps, or make room, and try again");
    }
    if (e.unreachable()) {
      return problem_response(503, "", "the database does not answer (restarting?); try again")
          .set_header("Retry-After", "1");
    }
  } catch (const std::exception& e) {
    if (log_) log_("internal error on " + request.method + " " + request.path + ": " + e.what());
  } catch (...) {
    if (log_) log_("internal error on " + request.method + " " + request.path);
  }
  return problem_response(500, "", "the server could not complete the request");
}

}  // namespace smcsim::server
