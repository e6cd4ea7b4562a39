#pragma once
// The range check every per-joint pair of a scenario takes (gains, limits, time constants,
// resolutions, noise): each component finite and >= 0 (or > 0), else an InputError naming the
// component, "/controller/c/1". One message for all: "must be a finite number > 0 (unit), got x".

#include <string>

#include <Eigen/Core>

#include "smcsim/errors.hpp"

namespace smcsim::detail {

enum class Bound { kNonNegative, kPositive };

/// Throws InputError at `path`/i for the first component of `v` that is not finite or not within
/// `bound`; `note` (units, what 0 means) goes in parentheses after the bound when not empty.
inline void require_each(const Eigen::Vector2d& v, const std::string& path, Bound bound,
                         const std::string& note = "") {
  for (Eigen::Index i = 0; i < 2; ++i) {
    const double x = v[i];
    if (!std::isfinite(x) || x < 0.0 || (bound == Bound::kPositive && x == 0.0)) {
      throw InputError(path + "/" + std::to_string(i),
                       std::string("must be a finite number ") +
                           (bound == Bound::kPositive ? "> 0" : ">= 0") +
                           (note.empty() ? "" : " (" + note + ")") + ", got " + format_number(x));
    }
  }
}

}  // namespace smcsim::detail
