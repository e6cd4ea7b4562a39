#include "smcsim/trajectory.hpp"

#include <Eigen/LU>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <utility>

#include "overloaded.hpp"
#include "smcsim/errors.hpp"
#include "smcsim/trig.hpp"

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

// A point of the path at progress σ ∈ [0, 1] and its distance from the base.
struct PathPoint {
  double progress;
  double radius;
};

// The closest and farthest points of the whole path from the base, in closed form.
std::pair<PathPoint, PathPoint> radius_extremes(const Trajectory& trajectory) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  return std::visit(
      Overloaded{[&](const Circle& c) {
                   // x(ψ) = c + r (cos ψ, -sin ψ): farthest where (cos ψ, -sin ψ) points along c.
                   const double dist = c.center.norm();
                   double psi_far = dist > 0.0 ? std::atan2(-c.center[1], c.center[0]) : 0.0;
                   if (psi_far < 0.0) psi_far += kTwoPi;
                   double psi_near = psi_far + std::numbers::pi;
                   if (psi_near >= kTwoPi) psi_near -= kTwoPi;
                   return std::pair{PathPoint{psi_near / kTwoPi, std::abs(dist - c.radius)},
                                    PathPoint{psi_far / kTwoPi, dist + c.radius}};
                 },
                 [&](const Line& l) {
                   const Eigen::Vector2d delta = l.end - l.start;
                   const double len2 = delta.squaredNorm();
                   const double sigma_near =
                       len2 > 0.0 ? std::clamp(-l.start.dot(delta) / len2, 0.0, 1.0) : 0.0;
                   const PathPoint near{sigma_near, (l.start + sigma_near * delta).norm()};
                   const PathPoint far = l.end.norm() > l.start.norm()
                                             ? PathPoint{1.0, l.end.norm()}
                                             : PathPoint{0.0, l.start.norm()};
                   return std::pair{near, far};
                 }},
      trajectory);
}

// Inverse of the cycloidal law: the t in [0, T] at which σ(t) = sigma (σ is increasing).
double time_at_progress(double sigma, double period) {
  double lo = 0.0;
  double hi = period;
  for (int i = 0; i < 100 && hi - lo > 1e-12 * period; ++i) {
    const double mid = 0.5 * (lo + hi);
    (cycloidal_progress(mid, period).value < sigma ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

// The joint side of a desired state, from its Cartesian target and inverse kinematics.
DesiredState joint_targets(const ArmModel& model, DesiredState d, const JointSolution& ik) {
  d.q = ik.q;
  // Exact joint rates through the Jacobian, never finite differences of IK.
  const LinkAngles& angles = ik.angles;
  const Eigen::Matrix2d j_inv = jacobian(model, angles).inverse();
  d.dq = j_inv * d.dx;
  d.ddq = j_inv * (d.ddx - jacobian_dot(model, angles, d.dq) * d.dq);
  return d;
}

}  // namespace

PathProgress cycloidal_angle(double t, double period) {
  constexpr double kTwoPi = 2.0 * std::numbers::pi;
  if (t <= 0.0) return {0.0, 0.0, 0.0};
  if (t >= period) return {kTwoPi, 0.0, 0.0};
  const double w = kTwoPi / period;
  const double phase = w * t;
  const SinCos trig = sin_cos(phase);
  return {phase - trig.sin, w * (1.0 - trig.cos), w * w * trig.sin};
}

PathProgress cycloidal_progress(double t, double period) {
  if (t >= period) return {1.0, 0.0, 0.0};
  constexpr double kInverseTwoPi = 0.5 * std::numbers::inv_pi;
  const PathProgress psi = cycloidal_angle(t, period);
  return {psi.value * kInverseTwoPi, psi.rate * kInverseTwoPi, psi.accel * kInverseTwoPi};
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
            const PathProgress angle = cycloidal_angle(t, c.period);
            const double psi = angle.value;
            const double dpsi = angle.rate;
            const double ddpsi = angle.accel;
            const SinCos trig = sin_cos(psi);
            const double cp = trig.cos;
            const double sp = trig.sin;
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
  return joint_targets(model, d, solve_inverse_kinematics(model, d.x, elbow_of(trajectory)));
}

DesiredState desired_state(const ArmModel& model, const Trajectory& trajectory, double t,
                           double qd1_reference) {
  DesiredState d;
  cartesian_target(trajectory, t, d.x, d.dx, d.ddx);
  return joint_targets(
      model, d, solve_inverse_kinematics(model, d.x, elbow_of(trajectory), qd1_reference));
}

void check_reachable(const ArmModel& model, const Trajectory& trajectory) {
  const double margin = kReachMarginFraction * (model.l1 + model.l2);
  const double r_min = std::abs(model.l1 - model.l2) + margin;
  const double r_max = model.l1 + model.l2 - margin;
  // Exact extremes decide; this check runs before every simulation, so it must be cheap.
  const auto [near, far] = radius_extremes(trajectory);
  if (near.radius >= r_min && far.radius <= r_max) return;

  const double period = motion_time(trajectory);
  const auto fail = [&](double t, const Eigen::Vector2d& x) {
    throw InputError("/trajectory",
                     "the desired path leaves the reachable workspace at t = " + format_number(t) +
                         " s, point (" + format_number(x[0]) + ", " + format_number(x[1]) +
                         ") m: its distance " + format_number(x.norm()) +
                         " m from the base is outside [" + format_number(r_min) + ", " +
                         format_number(r_max) + "] m (the annulus [|l1 - l2|, l1 + l2] less a " +
                         format_number(margin) + " m margin from its singular edges)");
  };
  // Report the first failing instant a user can find on a plot of the path.
  Eigen::Vector2d x, dx, ddx;
  for (int k = 0; k <= kTrajectorySamples; ++k) {
    const double t = period * k / kTrajectorySamples;
    cartesian_target(trajectory, t, x, dx, ddx);
    if (x.norm() < r_min || x.norm() > r_max) fail(t, x);
  }
  // The violation is narrower than the sampling: report the extreme point itself.
  const PathPoint worst = near.radius < r_min ? near : far;
  const double t = time_at_progress(worst.progress, period);
  cartesian_target(trajectory, t, x, dx, ddx);
  fail(t, x);
}

}  // namespace smcsim
