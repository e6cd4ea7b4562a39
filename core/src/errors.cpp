#include "smcsim/errors.hpp"

#include <charconv>
#include <cmath>
#include <utility>

namespace smcsim {

InputError::InputError(std::string path, const std::string& message)
    : std::invalid_argument(message), path_(std::move(path)) {}

KinematicsError::KinematicsError(Kind kind, const std::string& message)
    : std::domain_error(message), kind_(kind) {}

std::string format_number(double value) {
  if (std::isnan(value)) return "NaN";
  if (std::isinf(value)) return value > 0 ? "Infinity" : "-Infinity";
  char buffer[32];
  // Six significant digits keep messages readable; the exact value is in the request anyway.
  const auto [end, ec] =
      std::to_chars(buffer, buffer + sizeof buffer, value, std::chars_format::general, 6);
  return ec == std::errc{} ? std::string(buffer, end) : std::string("?");
}

}  // namespace smcsim
