// Actuator: validation and the lag's constant factors (the dynamics are inline in the header).
#include "smcsim/actuator.hpp"

#include <cmath>
#include <string>

#include "smcsim/errors.hpp"
#include "validation.hpp"

namespace smcsim {

void Actuator::validate() const {
  detail::require_each(time_constant, "/actuator/time_constant", detail::Bound::kNonNegative,
                       "s; 0 = no lag");
  if (delay_periods < 0 || delay_periods > kMaxDelayPeriods) {
    throw InputError("/actuator/delay_periods",
                     "must be an integer in [0, " + std::to_string(kMaxDelayPeriods) +
                         "] (control periods), got " + std::to_string(delay_periods));
  }
  if (rate_limit) {
    // Joint by joint, its range and then the lag it needs, so that the first error is named.
    for (Eigen::Index i = 0; i < 2; ++i) {
      const double r = (*rate_limit)[i];
      if (!std::isfinite(r) || r <= 0.0) {
        throw InputError("/actuator/rate_limit/" + std::to_string(i),
                         "must be a finite number > 0 (N·m/s), got " + format_number(r));
      }
      if (time_constant[i] == 0.0) {
        throw InputError("/actuator/rate_limit/" + std::to_string(i),
                         "a rate limit needs a lag on that joint: /actuator/time_constant/" +
                             std::to_string(i) + " is 0 (the torque would jump, at any rate)");
      }
    }
  }
}

Eigen::Vector2d inverse_time_constants(const Actuator& actuator) {
  Eigen::Vector2d out;
  for (Eigen::Index i = 0; i < 2; ++i) {
    out[i] = actuator.time_constant[i] > 0.0 ? 1.0 / actuator.time_constant[i] : 0.0;
  }
  return out;
}

}  // namespace smcsim
