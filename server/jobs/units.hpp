#pragma once
// Names and SI units of what a sweep varies (JSON Pointers into the job spec) and of the
// metrics: the one table axis labels and the API's units take them from. Units as in
// schemas/job.schema.json and core/include/smcsim/metrics.hpp. Header only: the plots library
// uses it without linking the service.

#include <string>
#include <string_view>

namespace smcsim::server {

struct NamedUnit {
  std::string_view key;   ///< a JSON Pointer of the job spec, or a metric name
  std::string_view name;  ///< what a reader calls it
  std::string_view unit;  ///< SI unit, "" for a pure number or a choice
};

/// Fields of the job spec. A pointer into an array (/controller/c/0) takes the array's row.
inline constexpr NamedUnit kFieldUnits[] = {
    {"/controller", "controller", ""},
    {"/controller/type", "controller type", ""},
    {"/controller/tau0", "tau0", "N·m"},
    {"/controller/c", "c", "1/s"},
    {"/controller/boundary_layer", "phi", "rad/s"},
    {"/controller/k1", "k1", "N·m/(rad/s)^½"},
    {"/controller/k2", "k2", "N·m/s"},
    {"/controller/kp", "kp", "1/s²"},
    {"/controller/kd", "kd", "1/s"},
    {"/robot/m1", "m1", "kg"},
    {"/robot/m2", "m2", "kg"},
    {"/robot/l1", "l1", "m"},
    {"/robot/l2", "l2", "m"},
    {"/robot/friction", "friction", "N·m·s/rad"},
    {"/plant/payload", "payload", "kg"},
    {"/torque_limit", "torque limit", "N·m"},
    {"/disturbance/constant", "constant disturbance", "N·m"},
    {"/disturbance/amplitude", "disturbance amplitude", "N·m"},
    {"/disturbance/frequency", "disturbance frequency", "Hz"},
    {"/trajectory", "trajectory", ""},
    {"/trajectory/center", "centre", "m"},
    {"/trajectory/radius", "radius", "m"},
    {"/trajectory/period", "period", "s"},
    {"/trajectory/start", "start", "m"},
    {"/trajectory/end", "end", "m"},
    {"/trajectory/duration", "motion time", "s"},
    {"/simulation/duration", "duration", "s"},
    {"/simulation/control_period", "Ts", "s"},
    {"/simulation/substeps", "substeps", ""},
    {"/simulation/record_every", "record_every", ""},
    {"/simulation/reach_threshold", "reach threshold", "rad/s"},
    {"/simulation/chattering_cutoff", "chattering cutoff", "Hz"},
    {"/simulation/initial_state/q", "q(0)", "rad"},
    {"/simulation/initial_state/dq", "q'(0)", "rad/s"},
};

/// The metrics of a run (GET /v1/jobs/{id} "metrics").
inline constexpr NamedUnit kMetricUnits[] = {
    {"rms_joint_error", "rms_joint_error", "rad"},
    {"max_joint_error", "max_joint_error", "rad"},
    {"rms_ee_error", "rms_ee_error", "m"},
    {"max_ee_error", "max_ee_error", "m"},
    {"final_ee_error", "final_ee_error", "m"},
    {"reaching_time", "reaching_time", "s"},
    {"max_abs_tau", "max_abs_tau", "N·m"},
    {"control_energy", "control_energy", "N²·m²·s"},
    {"torque_variation", "torque_variation", "N·m/s"},
    {"rms_torque_rate", "rms_torque_rate", "N·m/s"},
    {"chattering_power", "chattering_power", "1"},
    {"chattering_frequency", "chattering_frequency", "Hz"},
    {"switching_rate", "switching_rate", "1/s"},
};

template <std::size_t N>
const NamedUnit* find_unit(const NamedUnit (&table)[N], std::string_view key) {
  for (const NamedUnit& u : table) {
    if (u.key == key) return &u;
  }
  return nullptr;
}

/// "name (unit)", or the name alone when it has no unit.
inline std::string with_unit(std::string_view name, std::string_view unit) {
  std::string out(name);
  if (!unit.empty() && unit != "1") out += " (" + std::string(unit) + ")";
  return out;
}

/// An axis label for a varied field: "tau0 (N·m)"; "c, joint 1 (1/s)" for /controller/c/0;
/// "centre x (m)" for /trajectory/center/0; the pointer itself when the table lacks it.
inline std::string field_label(std::string_view pointer) {
  if (const NamedUnit* u = find_unit(kFieldUnits, pointer)) return with_unit(u->name, u->unit);
  const std::size_t slash = pointer.rfind('/');
  const std::string_view row = pointer.substr(0, slash), index = pointer.substr(slash + 1);
  const NamedUnit* u = slash == std::string_view::npos ? nullptr : find_unit(kFieldUnits, row);
  if (u == nullptr || (index != "0" && index != "1")) return std::string(pointer);
  const bool point =
      row == "/trajectory/center" || row == "/trajectory/start" || row == "/trajectory/end";
  const std::string part =
      point ? (index == "0" ? " x" : " y") : (index == "0" ? ", joint 1" : ", joint 2");
  return with_unit(std::string(u->name) + part, u->unit);
}

/// An axis label for a metric: "rms_ee_error (m)"; the name itself when the table lacks it.
inline std::string metric_label(std::string_view metric) {
  const NamedUnit* u = find_unit(kMetricUnits, metric);
  return u ? with_unit(u->name, u->unit) : std::string(metric);
}

}  // namespace smcsim::server
