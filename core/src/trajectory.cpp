#include "smcsim/trajectory.hpp"

#include <Eigen/LU>

#include <cmath>
#include <numbers>
#include <string>

#include "overloaded.hpp"
#include "smcsim/errors.hpp"

namespace smcsim {
namespace {

using detail::Overloaded;

void require_finite(const Eigen::Vector2d& v, const std::string& path) {
  for (Eigen::Index i = 0; i < 2; ++i) {
    if (!std::isfinite(v[i])) {
      throw InputError(path + "/" + std::to_string(i), "must be a finite number");
    }
  }
}

void require_positive(double value, const std::string& path) {
  if (!std::isfinite(value) || value <= 0.0) {
    throw InputError(path, "must be a finite number > 0, got " + format_number(value));
  }
}

}  // namespace

PathProgress cycloidal_progress(double t, double period) {
  if (t <= 0.0) return {0.0, 0.0, 0.0};
  if (t >= period) return {1.0, 0.0, 0.0};
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  const double w = kTwoPi / period;
  const double phase = w * t;
  return {(phase - std::sin(phase)) / kTwoPi, (1.0 - std::cos(phase)) / period,
          w * std::sin(phase) / period};
}

double motion_time(const Trajectory& trajectory) {
  return std::visit(Overloaded{[](const Circle& c) { return c.period; },
                               [](const Line& l) { return l.duration; }},
                    trajectory);
}

Elbow elbow_of(const Trajectory& trajectory) {
  return std::visit([](const auto& path) { return path.elbow; }, trajectory);
}

void validate(const Trajectory& trajectory) {
  std::visit(Overloaded{[](const Circle& c) {
                          require_finite(c.center, "/trajectory/center");
                          require_positive(c.radius, "/trajectory/radius");
                          require_positive(c.period, "/trajectory/period");
                        },
                        [](const Line& l) {
                          require_finite(l.start, "/trajectory/start");
                          require_finite(l.end, "/trajectory/end");
                          require_positive(l.duration, "/trajectory/duration");
                        }},
             trajectory);
}

void cartesian_target(const Trajectory& trajectory, double t, Eigen::Vector2d& x,
                      Eigen::Vector2d& dx, Eigen::Vector2d& ddx) {
  std::visit(
      Overloaded{
          [&](const Circle& c) {
            constexpr double kTwoPi = 2.0 * std::numbers::pi;
            const PathProgress s = cycloidal_progress(t, c.period);
            const double psi = kTwoPi * s.value;
            const double dpsi = kTwoPi * s.rate;
            const double ddpsi = kTwoPi * s.accel;
            const double cp = std::cos(psi);
            const double sp = std::sin(psi);
            const double r = c.radius;
            x = {c.center[0] + r * cp, c.center[1] - r * sp};
            dx = {-r * sp * dpsi, -r * cp * dpsi};
            ddx = {-r * (cp * dpsi * dpsi + sp * ddpsi), r * (sp * dpsi * dpsi - cp * ddpsi)};
          },
          [&](const Line& l) {
            const PathProgress s = cycloidal_progress(t, l.duration);
            const Eigen::Vector2d delta = l.end - l.start;
            x = l.start + s.value * delta;
            dx = s.rate * delta;
            ddx = s.accel * delta;
          }},
      trajectory);
}

DesiredState desired_state(const ArmModel& model, const Trajectory& trajectory, double t) {
  DesiredState d;
  cartesian_target(trajectory, t, d.x, d.dx, d.ddx);
  d.q = inverse_kinematics(model, d.x, elbow_of(trajectory));
  // Exact joint rates through the Jacobian, never finite differences of IK.
  const Eigen::Matrix2d j_inv = jacobian(model, d.q).inverse();
  d.dq = j_inv * d.dx;
  d.ddq = j_inv * (d.ddx - jacobian_dot(model, d.q, d.dq) * d.dq);
  return d;
}

void check_reachable(const ArmModel& model, const Trajectory& trajectory) {
  const double margin = kReachMarginFraction * (model.l1 + model.l2);
  const double r_min = std::abs(model.l1 - model.l2) + margin;
  const double r_max = model.l1 + model.l2 - margin;
  const double period = motion_time(trajectory);
  Eigen::Vector2d x, dx, ddx;
  for (int k = 0; k <= kTrajectorySamples; ++k) {
    const double t = period * k / kTrajectorySamples;
    cartesian_target(trajectory, t, x, dx, ddx);
    const double r = x.norm();
    if (r < r_min || r > r_max) {
      throw InputError("/trajectory",
                       "the desired path leaves the reachable workspace at t = " +
                           format_number(t) + " s, point (" + format_number(x[0]) + ", " +
                           format_number(x[1]) + ") m: its distance " + format_number(r) +
                           " m from the base is outside [" + format_number(r_min) + ", " +
                           format_number(r_max) + "] m (the annulus [|l1 - l2|, l1 + l2] less a " +
                           format_number(margin) + " m margin from its singular edges)");
    }
  }
}

}  // namespace smcsim
