#pragma once
// The units of every number the API answers with, in one place: the job JSON's `units`
// object, the trace's CSV header (`t_s,q1_rad,...`) and JSON `units`, and plot and sweep axis
// labels (the name and unit of a varied field). Header only: the plots library uses it too.
// SI throughout (model notes); "1" is a dimensionless ratio.

#include <algorithm>
#include <array>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "smcsim/trace.hpp"

namespace smcsim::server::units {

/// A named quantity and its unit: `unit` as printed for people (UTF-8, "N·m"), `ascii` as the
/// suffix of a CSV column ("N_m": letters, digits and '_' only).
struct Unit {
  std::string_view name;
  std::string_view unit;
  std::string_view ascii;
};

/// Trace channels, in Channel order (the names of kChannelNames).
inline constexpr std::array<Unit, kChannelCount> kChannels = {{
    {"t", "s", "s"},
    {"q1", "rad", "rad"},
    {"q2", "rad", "rad"},
    {"dq1", "rad/s", "rad_per_s"},
    {"dq2", "rad/s", "rad_per_s"},
    {"qd1", "rad", "rad"},
    {"qd2", "rad", "rad"},
    {"dqd1", "rad/s", "rad_per_s"},
    {"dqd2", "rad/s", "rad_per_s"},
    {"s1", "rad/s", "rad_per_s"},
    {"s2", "rad/s", "rad_per_s"},
    {"tau1", "N·m", "N_m"},
    {"tau2", "N·m", "N_m"},
    {"x", "m", "m"},
    {"y", "m", "m"},
    {"xd", "m", "m"},
    {"yd", "m", "m"},
    {"tau_cmd1", "N·m", "N_m"},
    {"tau_cmd2", "N·m", "N_m"},
    {"q1_meas", "rad", "rad"},
    {"q2_meas", "rad", "rad"},
    {"dq1_meas", "rad/s", "rad_per_s"},
    {"dq2_meas", "rad/s", "rad_per_s"},
}};

static_assert(
    [] {
      for (std::size_t c = 0; c < kChannelCount; ++c) {
        if (kChannels[c].name != kChannelNames[c]) return false;
      }
      return true;
    }(),
    "units::kChannels follows kChannelNames");

/// The keys of a job's `metrics` (smcsim::Metrics as jobs/job_spec.hpp's to_json writes it).
/// The *_cmd ones are those of the controller's command tau_cmd, in the units of their twins.
inline constexpr std::array<Unit, 19> kMetrics = {{
    {"rms_joint_error", "rad", "rad"},
    {"max_joint_error", "rad", "rad"},
    {"rms_ee_error", "m", "m"},
    {"max_ee_error", "m", "m"},
    {"final_ee_error", "m", "m"},
    {"reaching_time", "s", "s"},
    {"first_reach_time", "s", "s"},
    {"on_manifold_fraction", "1", "1"},
    {"max_abs_tau", "N·m", "N_m"},
    {"control_energy", "N²·m²·s", "N2_m2_s"},
    {"torque_variation", "N·m/s", "N_m_per_s"},
    {"rms_torque_rate", "N·m/s", "N_m_per_s"},
    {"chattering_power", "1", "1"},
    {"chattering_frequency", "Hz", "Hz"},
    {"switching_rate", "1/s", "per_s"},
    {"torque_variation_cmd", "N·m/s", "N_m_per_s"},
    {"rms_torque_rate_cmd", "N·m/s", "N_m_per_s"},
    {"chattering_power_cmd", "1", "1"},
    {"chattering_frequency_cmd", "Hz", "Hz"},
}};

/// The keys of a job's `bounds` (smcsim::Bounds).
inline constexpr std::array<Unit, 7> kBounds = {{
    {"m_plus", "kg·m²", "kg_m2"},
    {"m_minus", "kg·m²", "kg_m2"},
    {"n_plus", "N·m", "N_m"},
    {"a_plus", "rad/s²", "rad_per_s2"},
    {"v_plus", "rad/s", "rad_per_s"},
    {"xi", "N·m", "N_m"},
    {"tau0_min", "N·m", "N_m"},
}};

/// The entry of `table` named `name`, if any.
constexpr std::optional<Unit> find(std::span<const Unit> table, std::string_view name) {
  const auto it =
      std::find_if(table.begin(), table.end(), [name](const Unit& u) { return u.name == name; });
  if (it == table.end()) return std::nullopt;
  return *it;
}

/// The unit of a metric ("m" for rms_ee_error), or none for a name that is not a metric.
constexpr std::optional<std::string_view> metric_unit(std::string_view metric) {
  const std::optional<Unit> u = find(kMetrics, metric);
  if (!u) return std::nullopt;
  return u->unit;
}

/// The CSV column of trace channel `c` (index into kChannelNames): name and unit, "q1_rad".
inline std::string csv_column(std::size_t c) {
  return std::string(kChannels.at(c).name) + "_" + std::string(kChannels.at(c).ascii);
}

/// A field of the job spec that a sweep can vary (a JSON Pointer), with the name a reader calls
/// it by and its unit ("" for a pure number or a choice).
struct Field {
  std::string_view pointer;
  std::string_view name;
  std::string_view unit;
};

/// Fields of the job spec. A pointer into an array (/controller/c/0) takes the array's row.
inline constexpr Field kFields[] = {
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
    {"/actuator", "actuator", ""},
    {"/actuator/time_constant", "actuator lag T", "s"},
    {"/actuator/delay_periods", "delay", "control periods"},
    {"/actuator/rate_limit", "torque rate limit", "N·m/s"},
    {"/sensor", "sensor", ""},
    {"/sensor/resolution", "encoder resolution", "rad"},
    {"/sensor/velocity", "velocity estimate", ""},
    {"/sensor/velocity_cutoff", "velocity cutoff", "Hz"},
    {"/sensor/noise", "sensor noise", ""},
    {"/sensor/noise/q", "angle noise σ", "rad"},
    {"/sensor/noise/dq", "velocity noise σ", "rad/s"},
    {"/sensor/noise/seed", "noise seed", ""},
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

/// "name (unit)", or the name alone when it has none (or is a ratio, "1").
inline std::string with_unit(std::string_view name, std::string_view unit) {
  std::string out(name);
  if (!unit.empty() && unit != "1") out += " (" + std::string(unit) + ")";
  return out;
}

/// The entry of kFields a varied field falls under, and for a pointer into an array row
/// (/controller/c/0) the part it names (", joint 1"; " x" of a point such as
/// /trajectory/center/0); null when the table lacks it.
struct FieldPart {
  const Field* field = nullptr;
  std::string part;
};
inline FieldPart find_field(std::string_view pointer) {
  const auto exact = [](std::string_view key) -> const Field* {
    for (const Field& f : kFields) {
      if (f.pointer == key) return &f;
    }
    return nullptr;
  };
  if (const Field* f = exact(pointer)) return {f, ""};
  const std::size_t slash = pointer.rfind('/');
  if (slash == std::string_view::npos) return {};
  const std::string_view row = pointer.substr(0, slash), index = pointer.substr(slash + 1);
  const Field* f = exact(row);
  if (f == nullptr || (index != "0" && index != "1")) return {};
  const bool point =
      row == "/trajectory/center" || row == "/trajectory/start" || row == "/trajectory/end";
  return {f, point ? (index == "0" ? " x" : " y") : (index == "0" ? ", joint 1" : ", joint 2")};
}

/// An axis label for a varied field: "tau0 (N·m)"; "c, joint 1 (1/s)" for /controller/c/0;
/// "centre x (m)" for /trajectory/center/0; the pointer itself when the table lacks it.
inline std::string field_label(std::string_view pointer) {
  const FieldPart f = find_field(pointer);
  if (f.field == nullptr) return std::string(pointer);
  return with_unit(std::string(f.field->name) + f.part, f.field->unit);
}

/// The unit of a varied field ("N·m" for /controller/tau0, "1/s" for /controller/c/0), ""
/// for a pure number, a choice, or a field the table lacks.
inline std::string_view field_unit(std::string_view pointer) {
  const FieldPart f = find_field(pointer);
  return f.field == nullptr ? std::string_view() : f.field->unit;
}

/// The CSV column of a metric, its name and unit as a trace column's: "rms_ee_error_m",
/// "torque_variation_N_m_per_s"; a ratio (unit "1") by its name alone.
inline std::string metric_column(std::string_view metric) {
  const std::optional<Unit> u = find(kMetrics, metric);
  if (!u || u->ascii == "1") return std::string(metric);
  return std::string(metric) + "_" + std::string(u->ascii);
}

/// An axis label for a metric: "rms_ee_error (m)"; the name itself when it is not a metric.
inline std::string metric_label(std::string_view metric) {
  const std::optional<std::string_view> unit = metric_unit(metric);
  return unit ? with_unit(metric, *unit) : std::string(metric);
}

}  // namespace smcsim::server::units
