#pragma once

#include <cstdint>

#include <Eigen/Core>

#include "smcsim/controllers.hpp"
#include "smcsim/desired_path.hpp"
#include "smcsim/simulator.hpp"
#include "smcsim/trace.hpp"

namespace smcsim {

/// Recomputes every channel of a recorded sample from its state (q, dq) alone, calling what
/// simulate() calls at that control instant: t_k = k Ts, the desired state followed through
/// every control period (so the q_d1 branch is the run's), the law with its state, the torque
/// limit and the tip's forward kinematics. It is what lets a stored trace keep only q and dq.
///
/// Exact, bit for bit, whenever the law's state at a recorded instant depends on recorded
/// instants only: always with record_every = 1; with record_every > 1 for every law but
/// super-twisting, whose integral advances at the unrecorded instants too (s and tau then
/// differ, and a codec must store them). The trace codec checks, it does not assume.
///
/// Owns its state; the scenario and the desired path must outlive it.
class TraceReplay {
 public:
  /// For a validated scenario (Scenario::validate()) with an ideal loop (ideal_loop(); else
  /// std::invalid_argument); `desired` as for simulate().
  explicit TraceReplay(const Scenario& scenario, const DesiredPath* desired = nullptr);

  /// Sample j of the record, j = 0, 1, ... in order, given its state; q and dq are copied.
  Sample next(const Eigen::Vector2d& q, const Eigen::Vector2d& dq);

  /// Control period index k of record sample j: j record_every, and the last control period
  /// for the sample taken at t = duration.
  [[nodiscard]] std::int64_t step_of(std::int64_t j) const;

  /// A prediction of sample j's dq from sample j - 1 (`previous`, with its t, q, dq, tau) over
  /// dt = t_j - t_{j-1}: one Heun step of the plant's dynamics with that torque held and the
  /// disturbance frozen at t_{j-1}. rad/s. Not the integrator: a codec stores the (small)
  /// difference to it, so any deterministic prediction is lossless; this one leaves about 20
  /// fewer significant bits than the plain value.
  [[nodiscard]] Eigen::Vector2d predict_dq(const Sample& previous, double dt) const;
  /// A prediction of sample j's q from sample j - 1 and sample j's dq: the trapezoidal rule,
  /// q_{j-1} + dt (dq_{j-1} + dq_j) / 2. rad.
  [[nodiscard]] static Eigen::Vector2d predict_q(const Sample& previous, const Eigen::Vector2d& dq,
                                                 double dt);

 private:
  const Scenario& scenario_;
  const DesiredPath* desired_;
  ArmModel plant_;
  std::int64_t steps_ = 0;
  std::int64_t next_sample_ = 0;
  std::int64_t step_ = -1;  // control period of desired_state_, -1 before the first
  DesiredState desired_state_;
  ControllerState controller_state_;
};

}  // namespace smcsim
