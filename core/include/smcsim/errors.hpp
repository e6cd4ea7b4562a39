#pragma once

#include <stdexcept>
#include <string>

namespace smcsim {

/// A scenario that cannot be simulated as given. `path()` is a JSON Pointer (RFC 6901) into
/// the job specification, e.g. "/controller/tau0" or "/trajectory", so that the server can
/// report which field is wrong without knowing the equations. The message says why.
class InputError : public std::invalid_argument {
 public:
  InputError(std::string path, const std::string& message);
  [[nodiscard]] const std::string& path() const noexcept { return path_; }

 private:
  std::string path_;
};

/// Inverse kinematics has no (regular) solution for the requested point.
class KinematicsError : public std::domain_error {
 public:
  enum class Kind {
    kUnreachable,  ///< |C| > 1: the point lies outside the annulus |l1 - l2| <= r <= l1 + l2
    kSingular,     ///< |C| = 1 (within tolerance): the Jacobian is not invertible there
  };
  KinematicsError(Kind kind, const std::string& message);
  [[nodiscard]] Kind kind() const noexcept { return kind_; }

 private:
  Kind kind_;
};

/// Shortest decimal text that reads back as the same double ("0.1", "2.5e-07"), for messages.
std::string format_number(double value);

}  // namespace smcsim
