#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "smcsim/actuator.hpp"
#include "smcsim/arm.hpp"
#include "smcsim/controllers.hpp"
#include "smcsim/metrics.hpp"
#include "smcsim/sensor.hpp"
#include "smcsim/trace.hpp"
#include "smcsim/trajectory.hpp"

namespace smcsim {

/// Torque disturbance on the plant: tau_dist(t) = constant + amplitude ⊙ sin(2π f t), N·m.
struct Disturbance {
  Eigen::Vector2d constant = Eigen::Vector2d::Zero();   ///< N·m
  Eigen::Vector2d amplitude = Eigen::Vector2d::Zero();  ///< N·m, >= 0
  double frequency = 0.0;                               ///< Hz, >= 0
};
Eigen::Vector2d disturbance_torque(const Disturbance& disturbance, double t);

/// Time grid, recording and initial state of a run.
struct SimulationOptions {
  double duration = 5.0;         ///< s, > 0, an integer multiple of control_period
  double control_period = 1e-3;  ///< Ts, s, > 0: the controller runs at t_k = k Ts (ZOH)
  int substeps = 4;              ///< RK4 steps per hold interval, 1..1000
  int record_every = 1;          ///< record every this many control periods (and at t = duration)
  std::optional<Eigen::Vector2d> q0;   ///< rad; default q_d(0)
  std::optional<Eigen::Vector2d> dq0;  ///< rad/s; default q_d'(0)
  double reach_threshold = 0.1;        ///< rad/s, ||s|| at which the manifold counts as reached
  /// Hz, fc of the chattering metrics (Metrics::chattering_power), > 0 and finite. At or above
  /// the Nyquist frequency of the record, 1 / (2 Ts record_every), nothing lies above it: the
  /// power is 0 and there is no frequency. Not rejected there, since the default would turn
  /// coarse recordings (Ts record_every >= 50 ms) that were always valid into errors.
  double chattering_cutoff = 10.0;
};

/// Upper limits on the size of one run, so that a job cannot exhaust memory.
inline constexpr std::int64_t kMaxControlSteps = 2'000'000;
inline constexpr std::int64_t kMaxSamples = 1'000'000;
/// |dq_i| above this (rad/s) is divergence, not motion.
inline constexpr double kMaxJointSpeed = 1e4;

/// Everything one run needs. `robot` is the nominal model the controller is designed with;
/// the plant is `with_payload(robot, payload)`. The loop, at each control instant t_k:
///
///   (q_m, dq_m) = sensor(q, dq)                    (sensor.hpp; exact by default)
///   tau_c       = torque_limit(law(q_m, dq_m, q_d)) (controllers.hpp)
///   tau_a       = actuator(tau_c delayed)          (actuator.hpp; tau_c at once by default)
///
/// and the plant M(q) q'' + N(q, q') + F q' = tau_a + tau_dist over the hold interval.
struct Scenario {
  ArmModel robot;
  double payload = 0.0;  ///< kg at the tip, plant only, >= 0
  Trajectory trajectory = Circle{};
  Controller controller = UnitVector{};
  std::optional<Eigen::Vector2d> torque_limit;  ///< N·m per joint, > 0, on the command
  Disturbance disturbance;
  Actuator actuator;
  Sensor sensor;
  SimulationOptions simulation;

  /// Whether the actuator and the sensor are both ideal (the paper's loop): the trace then has
  /// kIdealChannelCount channels and is exactly what it was before they existed.
  [[nodiscard]] bool ideal_loop() const { return actuator.ideal() && sensor.ideal(); }
  /// Channels of this run's trace: kIdealChannelCount for an ideal loop, else kChannelCount.
  [[nodiscard]] std::size_t channel_count() const {
    return ideal_loop() ? kIdealChannelCount : kChannelCount;
  }

  /// Throws InputError (with the JSON Pointer of the field) for anything that cannot be
  /// simulated: invalid numbers, a path outside the reachable workspace, a run above
  /// kMaxControlSteps or kMaxSamples, a duration that is not a multiple of Ts.
  void validate() const;

  /// Number of control periods, duration / Ts (validated to be an integer).
  [[nodiscard]] std::int64_t control_steps() const;
  /// Number of recorded samples, t = 0 and t = duration included.
  [[nodiscard]] std::int64_t sample_count() const;
};

enum class Outcome { kSucceeded, kDiverged, kCanceled };

struct Result {
  Outcome outcome = Outcome::kSucceeded;
  std::string message;  ///< why, when not kSucceeded
  Trace trace;          ///< up to the last finite sample for kDiverged / kCanceled
  Metrics metrics;      ///< over `trace`
};

/// Observer called with the fraction done (0..1) about every kHookEveryRk4Steps RK4 steps
/// (about 0.5 ms of work in a Release build) and once at the end; return false to cancel.
using ProgressHook = std::function<bool(double fraction_done)>;
inline constexpr std::int64_t kHookEveryRk4Steps = 4096;

class DesiredPath;

/// Runs the scenario: the controller is sampled at t_k = k Ts and held (zero-order hold); the
/// plant is integrated with `substeps` RK4 steps inside each hold interval, where the
/// right-hand side is smooth. Deterministic. Validates first (throws InputError).
///
/// `desired`, when given, supplies the desired states instead of computing them in the run
/// (precompute_desired_path(), desired_path.hpp): the result is bit for bit the same, and the
/// many runs of a sweep on one path share one computation. It must match the scenario
/// (matches(): the same nominal robot, trajectory, control_period and control_steps()); a path
/// that does not is a programming error and throws std::invalid_argument (not an InputError:
/// nothing in the scenario is wrong), rather than silently running slower or on another path.
Result simulate(const Scenario& scenario, const ProgressHook& hook = {},
                const DesiredPath* desired = nullptr);

/// simulate()'s run in pieces: paused after any recorded sample and resumed, for a caller that
/// takes the samples a block at a time instead of holding the whole trace (a long run simulated
/// again to be served as it runs). simulate() is this run advanced to its end, so the samples
/// are the same, bit for bit. No metrics: they need the whole trace.
///
/// Owns its state; the scenario and the desired path must outlive it.
class Simulation {
 public:
  /// Validates the scenario (throws InputError) and checks `desired` as simulate() does.
  explicit Simulation(const Scenario& scenario, const DesiredPath* desired = nullptr);
  /// The scenario is held by reference: a temporary would dangle.
  explicit Simulation(Scenario&& scenario, const DesiredPath* desired = nullptr) = delete;

  /// Appends the next samples, at most `max_samples` (> 0), to `out`; false once the run has
  /// ended (outcome() says how: diverged, canceled by `hook`, or at t = duration), after the
  /// samples up to its end. `hook` as for simulate(), called with the fraction done.
  bool advance(Trace& out, std::int64_t max_samples, const ProgressHook& hook = {});
  bool advance(std::vector<Sample>& out, std::int64_t max_samples, const ProgressHook& hook = {});

  [[nodiscard]] bool ended() const { return ended_; }
  /// kSucceeded until the run ends otherwise.
  [[nodiscard]] Outcome outcome() const { return outcome_; }
  /// Why, when outcome() is not kSucceeded.
  [[nodiscard]] const std::string& message() const { return message_; }

 private:
  friend bool can_advance_together(const Simulation& a, const Simulation& b);
  friend void advance_together(Simulation& a, Trace& out_a, const ProgressHook& hook_a,
                               Simulation& b, Trace& out_b, const ProgressHook& hook_b);
  friend Result result_of(const Simulation& run, Trace trace);
  // advance_together()'s loop, the lag's state in two more lanes of columns when kLagged.
  template <bool kLagged>
  static void advance_pair(Simulation& a, Trace& out_a, const ProgressHook& hook_a,
                           Simulation& b, Trace& out_b, const ProgressHook& hook_b);
  // The loop's state, kept in a local while the loop runs and stored back at a pause:
  // members would be reloaded after every call the compiler cannot see through (recording a
  // sample), in the step loop's dependency chain.
  struct Cursor {
    DesiredState d;
    Eigen::Matrix<double, 4, 1> x;
    ControllerState controller_state;
    std::int64_t k;
    // Only with an actuator or a sensor section: the torque acting on the arm at t_k (a state
    // when lagged) and what the sensor remembers.
    Eigen::Vector2d tau_a;
    SensorState sensor;
  };
  template <class Out>
  bool run(Out& out, std::int64_t max_samples, const ProgressHook& hook);
  // Control instant c.k: the divergence check, the law, the sample, the hook. False when the
  // run ends there; else `tau` is the torque held until t_(k+1).
  template <class Out>
  bool instant(Cursor& c, Out& out, const ProgressHook& hook, Eigen::Vector2d& tau);
  // instant()'s law and sample through the sensor, the delay and the actuator: `tau` is the
  // command at the actuator for the hold (the applied torque unless lagged).
  template <class Out>
  void measured_instant(Cursor& c, Out& out, double t, Eigen::Vector2d& tau);
  // Integrates the hold interval from t_k with `tau`; c.k becomes k + 1.
  void hold(Cursor& c, const Eigen::Vector2d& tau) const;
  // hold() with the actuator's lag integrated beside the arm, `u` at the actuator.
  void lagged_hold(Cursor& c, const Eigen::Vector2d& u) const;
  // Once a run has ended at t = duration, `hook` hears the fraction 1.
  void report_end(const ProgressHook& hook) const;

  const Scenario& scenario_;
  const DesiredPath* desired_;
  ArmModel plant_;
  std::int64_t steps_;
  bool disturbed_;
  bool measured_;  // an actuator or sensor section: measured_instant()
  bool lagged_;    // lagged_hold()
  Eigen::Vector2d inverse_t_;  // inverse_time_constants(actuator)
  double alpha_;               // filter_gain(sensor, Ts)
  // The last delay_periods commands, command k at k % delay_periods: allocated once, here.
  std::vector<Eigen::Vector2d> delay_line_;
  Cursor cursor_;
  bool ended_ = false;
  Outcome outcome_ = Outcome::kSucceeded;
  std::string message_;
};

/// What two runs must have in common for advance_together() to step them in one loop: the
/// same control_period and substeps, no disturbance (its torque is a function of the stage
/// time, kept out of the lanes), and a lag on both or on neither (a lagged run's state carries
/// the applied torque: two more columns of lanes). Durations, laws, plants, time constants,
/// rate limits, sensors, delays and recording may differ.
struct LoopShape {
  double control_period = 0.0;  ///< s
  int substeps = 0;
  bool disturbed = false;
  bool lagged = false;  ///< Actuator::lagged()
  /// Whether runs of these shapes can share a loop.
  [[nodiscard]] bool pairs_with(const LoopShape& other) const {
    return !disturbed && !other.disturbed && lagged == other.lagged &&
           control_period == other.control_period && substeps == other.substeps;
  }
};
LoopShape loop_shape(const Scenario& scenario);

/// Whether advance_together() can step the two runs in one loop now: their shapes pair, neither
/// has ended, and both are at the same instant.
[[nodiscard]] bool can_advance_together(const Simulation& a, const Simulation& b);

/// Advances two runs together, each in a lane of one SIMD register through every RK4 stage,
/// until one of them ends (its duration, diverged, canceled by its hook); the other is left
/// paused at its next instant, to go on with advance(). The stage chain is latency bound (a
/// division waits for the state, the next state for the division), so two independent chains
/// take little longer than one. Every lane is the scalar run's IEEE operations in the same
/// order: each trace, outcome and message is bit for bit that of the run advanced alone. Does
/// nothing unless can_advance_together().
void advance_together(Simulation& a, Trace& out_a, const ProgressHook& hook_a, Simulation& b,
                      Trace& out_b, const ProgressHook& hook_b);

/// The Result of an ended run from the samples it appended to `trace`: its outcome, message
/// and metrics (simulate()'s, for runs driven piece by piece).
Result result_of(const Simulation& run, Trace trace);

/// simulate() of two scenarios through advance_together(), each then advanced to its end: the
/// same two Results. The first to end waits for the other.
std::array<Result, 2> simulate_pair(const Scenario& a, const Scenario& b,
                                    const ProgressHook& hook_a = {},
                                    const ProgressHook& hook_b = {},
                                    const DesiredPath* desired_a = nullptr,
                                    const DesiredPath* desired_b = nullptr);

}  // namespace smcsim
