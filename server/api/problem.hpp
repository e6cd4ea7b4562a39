#pragma once

#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "api/http_types.hpp"

namespace smcsim::server {

/// One field-level error of a problem: a JSON Pointer into the request body and why.
struct FieldError {
  std::string path;
  std::string message;
};

/// An error answer, thrown by handlers and turned into an RFC 9457 problem+json response by
/// the router (the one place where exceptions become HTTP).
class ApiError : public std::runtime_error {
 public:
  ApiError(int status, std::string title, std::string detail, std::vector<FieldError> errors = {});
  [[nodiscard]] int status() const noexcept { return status_; }
  [[nodiscard]] const std::string& title() const noexcept { return title_; }
  [[nodiscard]] const std::vector<FieldError>& errors() const noexcept { return errors_; }
  [[nodiscard]] const std::vector<std::pair<std::string, std::string>>& headers() const noexcept {
    return headers_;
  }
  ApiError& with_header(std::string name, std::string value) {
    headers_.emplace_back(std::move(name), std::move(value));
    return *this;
  }

 private:
  int status_;
  std::string title_;
  std::vector<FieldError> errors_;
  std::vector<std::pair<std::string, std::string>> headers_;
};

/// The RFC 9457 problem object {type, title (default: the reason phrase), status, detail,
/// errors: [{path, message}]}.
nlohmann::json problem_json(int status, const std::string& title, const std::string& detail,
                            const std::vector<FieldError>& errors = {});

/// problem_json() as an application/problem+json response.
Response problem_response(int status, const std::string& title, const std::string& detail,
                          const std::vector<FieldError>& errors = {});
Response problem_response(const ApiError& error);

/// The standard reason phrase ("Not Found") for a status code.
std::string reason_phrase(int status);

}  // namespace smcsim::server
