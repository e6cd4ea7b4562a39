#include "api/http_types.hpp"

#include <algorithm>
#include <cctype>
#include <stdexcept>

namespace smcsim::server {

bool HeaderLess::operator()(const std::string& a, const std::string& b) const {
  return std::lexicographical_compare(a.begin(), a.end(), b.begin(), b.end(), [](char x, char y) {
    return std::tolower(static_cast<unsigned char>(x)) <
           std::tolower(static_cast<unsigned char>(y));
  });
}

std::optional<std::string> Request::header(const std::string& name) const {
  const auto it = headers.find(name);
  if (it == headers.end()) return std::nullopt;
  return it->second;
}

std::optional<std::string> Request::query_param(const std::string& name) const {
  const auto it = query.find(name);
  if (it == query.end()) return std::nullopt;
  return it->second;
}

const std::string& Request::param(const std::string& name) const {
  const auto it = path_params.find(name);
  if (it == path_params.end()) throw std::logic_error("route has no parameter " + name);
  return it->second;
}

std::optional<std::string> Response::header(const std::string& name) const {
  const HeaderLess less;
  for (const auto& [key, value] : headers) {
    if (!less(key, name) && !less(name, key)) return value;
  }
  return std::nullopt;
}

}  // namespace smcsim::server
