#pragma once
// The job specification (POST /v1/jobs body, schemas/job.schema.json) <-> smcsim::Scenario.

#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "smcsim/actuator.hpp"
#include "smcsim/bounds.hpp"
#include "smcsim/chattering.hpp"
#include "smcsim/metrics.hpp"
#include "smcsim/simulator.hpp"

namespace smcsim::server {

/// A parsed job: the scenario the core runs and the label the user gave it.
struct JobSpec {
  std::optional<std::string> name;
  Scenario scenario;
};

/// `key` escaped as one JSON Pointer reference token (RFC 6901: ~ -> ~0, / -> ~1).
std::string pointer_token(const std::string& key);
/// "a number", "an array", ...: for error messages.
std::string json_type_name(const nlohmann::json& value);

/// Longest accepted job name, characters.
inline constexpr std::size_t kMaxNameLength = 200;

/// Why a job's or sweep's name is refused, or nullopt for a good one: at most kMaxNameLength
/// code points, and, with `new_name` (a POST, not a stored spec read again, which an older
/// version may have accepted), no control character (C0, DEL or C1: U+0000 would cut the name
/// short in C clients and logs, a newline forge a log line).
std::optional<std::string> name_problem(const std::string& name, bool new_name);

/// Strict parse of a job body. Every shape problem is collected, not just the first: unknown
/// fields, wrong JSON types, arrays of the wrong length, unknown enum values. They are thrown
/// together as ApiError 400 with one FieldError (JSON Pointer) each. Values are not range
/// checked here: resolve() leaves that to the core (422). Missing fields take the paper's
/// defaults; simulation.duration defaults to the trajectory's motion time.
JobSpec parse_job_spec(const nlohmann::json& body);

/// Parses the body text (400 for malformed JSON, NaN, Infinity or numbers out of double
/// range), then parse_job_spec().
JobSpec parse_job_spec_text(const std::string& text);

/// Parses a request body as JSON; ApiError 400 when it is not valid JSON.
nlohmann::json parse_body_json(const std::string& text);

/// Validates the scenario (InputError -> 422 with its field path) and fills the initial state
/// with q_d(0), q_d'(0) when not given, so that the stored spec says exactly what ran.
void resolve(JobSpec& spec);

/// Which optional sections to_json() writes when they hold their defaults.
enum class IdealSections {
  kOmitted,  ///< the stored and answered spec: a job without them reads as it did before they
             ///< existed (older nodes parse it, an idempotent retry of an older POST matches)
  kWritten,  ///< every field, for a sweep whose points set /actuator/... or /sensor/... of any base
};

/// The fully resolved specification as JSON: every field present, parse_job_spec() of it
/// gives the same scenario back. The actuator and sensor sections are written out whole when
/// they are not ideal, and when they are only with IdealSections::kWritten (absent, they are
/// ideal); optional values absent are null (rate_limit, velocity_cutoff, noise.seed).
nlohmann::json to_json(const JobSpec& spec, IdealSections ideal = IdealSections::kOmitted);

/// `job` (a spec as JSON) with the actuator and sensor sections it lacks written out with their
/// defaults: a base a sweep point sets a field of those sections in.
nlohmann::json with_every_section(nlohmann::json job);

/// Body of POST /v1/bounds: {robot, trajectory, xi, actuator}, same rules as the job spec.
/// The actuator changes no bound; it only qualifies what tau0_min means (bounds_assumption()).
struct BoundsRequest {
  ArmModel robot;
  Trajectory trajectory = Circle{};
  double xi = 0.0;
  Actuator actuator;
};
/// Shape errors are 400 as for a job; an actuator outside its range (Actuator::validate())
/// throws InputError (422 at the router) once the shape is right.
BoundsRequest parse_bounds_request(const nlohmann::json& body);

/// What tau0_min assumes, for the answer's "assumes": null (nullopt) for an ideal actuator;
/// for one with a lag, a delay or a rate limit, a sentence saying that the sufficient condition
/// is derived for an ideal actuator and is no guarantee with this one.
std::optional<std::string> bounds_assumption(const Actuator& actuator);

nlohmann::json to_json(const Bounds& bounds);
nlohmann::json to_json(const smcsim::Metrics& metrics);
/// {"joints": [{"frequency", "torque_amplitude", "s_amplitude"} | null, ... joint 2],
///  "reason": string | null (null when empty)}: Hz, N·m, rad/s.
nlohmann::json to_json(const ChatteringPrediction& prediction);
/// The unit of every key of to_json(Metrics) and to_json(Bounds) (jobs/units.hpp), "1" for a
/// ratio: a job's `units`.
const nlohmann::json& units_json();

}  // namespace smcsim::server
