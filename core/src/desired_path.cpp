#include "smcsim/desired_path.hpp"

#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>
#include <variant>

#include "overloaded.hpp"
#include "smcsim/errors.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim {
namespace {

using detail::Overloaded;

// Bit for bit: equal inputs give bit-identical desired states, and nothing else is promised.
bool same_bits(double a, double b) {
  return std::memcmp(&a, &b, sizeof(double)) == 0;
}

bool same_bits(const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
  return same_bits(a[0], b[0]) && same_bits(a[1], b[1]);
}

bool same_arm(const ArmModel& a, const ArmModel& b) {
  return same_bits(a.m1, b.m1) && same_bits(a.m2, b.m2) && same_bits(a.l1, b.l1) &&
         same_bits(a.l2, b.l2) && same_bits(a.friction, b.friction);
}

bool same_trajectory(const Trajectory& a, const Trajectory& b) {
  if (a.index() != b.index()) return false;
  return std::visit(
      Overloaded{[&](const Circle& c) {
                   const Circle& o = std::get<Circle>(b);
                   return same_bits(c.center, o.center) && same_bits(c.radius, o.radius) &&
                          same_bits(c.period, o.period) && c.elbow == o.elbow;
                 },
                 [&](const Line& l) {
                   const Line& o = std::get<Line>(b);
                   return same_bits(l.start, o.start) && same_bits(l.end, o.end) &&
                          same_bits(l.duration, o.duration) && l.elbow == o.elbow;
                 }},
      a);
}

DesiredPath::Sample sample_of(const DesiredState& d) {
  return {d.x, d.q, d.dq, d.ddq};
}

}  // namespace

DesiredState DesiredPath::at(std::int64_t k) const {
  const Sample& s = samples_[static_cast<std::size_t>(k)];
  DesiredState d;
  d.x = s.x;
  d.dx.setZero();
  d.ddx.setZero();
  d.q = s.q;
  d.dq = s.dq;
  d.ddq = s.ddq;
  return d;
}

DesiredPath precompute_desired_path(const ArmModel& nominal, const Trajectory& trajectory,
                                    double control_period, std::int64_t steps) {
  if (steps < 1 || steps > kMaxControlSteps) {
    throw std::invalid_argument("precompute_desired_path: steps = " + std::to_string(steps) +
                                " outside [1, " + std::to_string(kMaxControlSteps) + "]");
  }
  if (!std::isfinite(control_period) || control_period <= 0.0) {
    throw std::invalid_argument("precompute_desired_path: control_period = " +
                                format_number(control_period) + " is not a finite number > 0");
  }
  DesiredPath path;
  path.robot_ = nominal;
  path.trajectory_ = trajectory;
  path.control_period_ = control_period;
  path.steps_ = steps;
  path.samples_.reserve(static_cast<std::size_t>(steps) + 1);
  // The same calls in the same order as simulate() without a path.
  DesiredState d = desired_state(nominal, trajectory, 0.0);
  path.samples_.push_back(sample_of(d));
  for (std::int64_t k = 1; k <= steps; ++k) {
    const double t = static_cast<double>(k) * control_period;
    d = desired_state(nominal, trajectory, t, d.q[0]);
    path.samples_.push_back(sample_of(d));
  }
  return path;
}

DesiredPath precompute_desired_path(const Scenario& scenario) {
  return precompute_desired_path(scenario.robot, scenario.trajectory,
                                 scenario.simulation.control_period, scenario.control_steps());
}

bool matches(const DesiredPath& path, const Scenario& scenario) {
  return path.steps() == scenario.control_steps() &&
         same_bits(path.control_period(), scenario.simulation.control_period) &&
         same_arm(path.robot(), scenario.robot) &&
         same_trajectory(path.trajectory(), scenario.trajectory);
}

}  // namespace smcsim
