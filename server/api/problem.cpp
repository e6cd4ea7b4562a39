#include "api/problem.hpp"

#include <nlohmann/json.hpp>

namespace smcsim::server {

ApiError::ApiError(int status, std::string title, std::string detail,
                   std::vector<FieldError> errors)
    : std::runtime_error(std::move(detail)),
      status_(status),
      title_(std::move(title)),
      errors_(std::move(errors)) {}

std::string reason_phrase(int status) {
  switch (status) {
    case 400:
      return "Bad Request";
    case 401:
      return "Unauthorized";
    case 404:
      return "Not Found";
    case 405:
      return "Method Not Allowed";
    case 406:
      return "Not Acceptable";
    case 409:
      return "Conflict";
    case 411:
      return "Length Required";
    case 413:
      return "Content Too Large";
    case 415:
      return "Unsupported Media Type";
    case 422:
      return "Unprocessable Content";
    case 500:
      return "Internal Server Error";
    case 503:
      return "Service Unavailable";
    case 507:
      return "Insufficient Storage";
    default:
      return "Error";
  }
}

nlohmann::json problem_json(int status, const std::string& title, const std::string& detail,
                            const std::vector<FieldError>& errors) {
  nlohmann::json list = nlohmann::json::array();
  for (const FieldError& e : errors) list.push_back({{"path", e.path}, {"message", e.message}});
  return {{"type", "about:blank"},
          {"title", title.empty() ? reason_phrase(status) : title},
          {"status", status},
          {"detail", detail},
          {"errors", std::move(list)}};
}

Response problem_response(int status, const std::string& title, const std::string& detail,
                          const std::vector<FieldError>& errors) {
  Response r;
  r.status = status;
  r.content_type = "application/problem+json";
  // Details may quote request text: never let a stray byte turn an error into an exception.
  r.body = problem_json(status, title, detail, errors)
               .dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return r;
}

Response problem_response(const ApiError& error) {
  Response r = problem_response(error.status(), error.title(), error.what(), error.errors());
  for (const auto& [name, value] : error.headers()) r.set_header(name, value);
  return r;
}

}  // namespace smcsim::server
