#include "jobs/job_spec.hpp"

#include <cmath>
#include <cstdio>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <span>
#include <string_view>
#include <vector>

#include "api/problem.hpp"
#include "jobs/strict_json.hpp"
#include "jobs/units.hpp"
#include "smcsim/errors.hpp"

namespace smcsim::server {
namespace {

using nlohmann::json;

// Walks a body and collects every shape error with its JSON Pointer.
class Reader {
 public:
  std::vector<FieldError> errors;
  // Values the schema accepts but no simulation can: reported as 422 when the shape is fine.
  std::vector<FieldError> range_errors;

  void fail(const std::string& path, const std::string& message) {
    errors.push_back({path.empty() ? "" : path, message});
  }

  // The object at parent[key], or nullptr when absent (or not an object: then an error).
  const json* object(const json& parent, const char* key, const std::string& path,
                     std::initializer_list<std::string_view> allowed) {
    const auto it = parent.find(key);
    if (it == parent.end()) return nullptr;
    return as_object(*it, path, allowed);
  }

  const json* as_object(const json& value, const std::string& path,
                        std::initializer_list<std::string_view> allowed) {
    if (!value.is_object()) {
      fail(path, "must be an object, got " + json_type_name(value));
      return nullptr;
    }
    for (const auto& [key, unused] : value.items()) {
      bool known = false;
      for (const std::string_view a : allowed) known = known || key == a;
      if (!known) {
        std::string list;
        for (const std::string_view a : allowed)
          list += (list.empty() ? "" : ", ") + std::string(a);
        fail(path + "/" + pointer_token(key),
             "unknown field '" + key + "' (allowed: " + list + ")");
      }
    }
    return &value;
  }

  void number(const json* obj, const char* key, const std::string& path, double& out) {
    if (!obj) return;
    const auto it = obj->find(key);
    if (it == obj->end()) return;
    if (!it->is_number()) {
      fail(path, "must be a number, got " + json_type_name(*it));
      return;
    }
    out = it->get<double>();
  }

  void integer(const json* obj, const char* key, const std::string& path, int& out) {
    if (!obj) return;
    const auto it = obj->find(key);
    if (it == obj->end()) return;
    // JSON Schema's "integer" is any number with a zero fractional part, 4.0 included.
    const double v = it->is_number() ? it->get<double>() : std::numeric_limits<double>::quiet_NaN();
    if (!it->is_number() || v != std::floor(v)) {
      fail(path, "must be an integer, got " + (it->is_number() ? it->dump() : json_type_name(*it)));
      return;
    }
    if (std::abs(v) > 1e9) {
      range_errors.push_back({path, "must be an integer of at most 1e9, got " + it->dump()});
      return;
    }
    out = static_cast<int>(v);
  }

  void vec2(const json* obj, const char* key, const std::string& path, Eigen::Vector2d& out) {
    if (!obj) return;
    const auto it = obj->find(key);
    if (it == obj->end()) return;
    read_vec2(*it, path, out);
  }

  bool read_vec2(const json& v, const std::string& path, Eigen::Vector2d& out) {
    if (!v.is_array() || v.size() != 2) {
      fail(path,
           "must be an array of 2 numbers, got " +
               (v.is_array() ? "an array of " + std::to_string(v.size()) : json_type_name(v)));
      return false;
    }
    bool ok = true;
    for (std::size_t i = 0; i < 2; ++i) {
      if (!v[i].is_number()) {
        fail(path + "/" + std::to_string(i), "must be a number, got " + json_type_name(v[i]));
        ok = false;
      } else {
        out[static_cast<Eigen::Index>(i)] = v[i].get<double>();
      }
    }
    return ok;
  }

  // The index of obj[key] in `names`, `fallback` when absent, -1 (and an error) when unknown.
  int choice(const json* obj, const char* key, const std::string& path,
             std::initializer_list<std::string_view> names, int fallback) {
    if (!obj) return fallback;
    const auto it = obj->find(key);
    if (it == obj->end()) return fallback;
    std::string list;
    for (const std::string_view n : names) list += (list.empty() ? "" : ", ") + std::string(n);
    if (!it->is_string()) {
      fail(path, "must be one of " + list + ", got " + json_type_name(*it));
      return -1;
    }
    int index = 0;
    for (const std::string_view n : names) {
      if (it->get<std::string>() == n) return index;
      ++index;
    }
    fail(path, "must be one of " + list + ", got '" + it->get<std::string>() + "'");
    return -1;
  }
};

void read_robot(Reader& r, const json& body, ArmModel& robot) {
  const json* o = r.object(body, "robot", "/robot", {"m1", "m2", "l1", "l2", "friction"});
  r.number(o, "m1", "/robot/m1", robot.m1);
  r.number(o, "m2", "/robot/m2", robot.m2);
  r.number(o, "l1", "/robot/l1", robot.l1);
  r.number(o, "l2", "/robot/l2", robot.l2);
  r.vec2(o, "friction", "/robot/friction", robot.friction);
}

void read_trajectory(Reader& r, const json& body, Trajectory& trajectory) {
  const auto it = body.find("trajectory");
  if (it == body.end()) return;
  if (!it->is_object()) {
    r.fail("/trajectory", "must be an object, got " + json_type_name(*it));
    return;
  }
  const int type = r.choice(&*it, "type", "/trajectory/type", {"circle", "line"}, 0);
  const auto elbow = [&](const json* o, Elbow& out) {
    const int e = r.choice(o, "elbow", "/trajectory/elbow", {"down", "up"}, 0);
    out = e == 1 ? Elbow::kUp : Elbow::kDown;
  };
  if (type == 0) {
    Circle c;
    const json* o =
        r.as_object(*it, "/trajectory", {"type", "center", "radius", "period", "elbow"});
    r.vec2(o, "center", "/trajectory/center", c.center);
    r.number(o, "radius", "/trajectory/radius", c.radius);
    r.number(o, "period", "/trajectory/period", c.period);
    elbow(o, c.elbow);
    trajectory = c;
  } else if (type == 1) {
    Line l;
    const json* o = r.as_object(*it, "/trajectory", {"type", "start", "end", "duration", "elbow"});
    r.vec2(o, "start", "/trajectory/start", l.start);
    r.vec2(o, "end", "/trajectory/end", l.end);
    r.number(o, "duration", "/trajectory/duration", l.duration);
    elbow(o, l.elbow);
    trajectory = l;
  }
}

void read_controller(Reader& r, const json& body, Controller& controller) {
  const auto it = body.find("controller");
  if (it == body.end()) return;
  if (!it->is_object()) {
    r.fail("/controller", "must be an object, got " + json_type_name(*it));
    return;
  }
  const int type =
      r.choice(&*it, "type", "/controller/type",
               {"unit_vector", "componentwise", "super_twisting", "computed_torque"}, 0);
  switch (type) {
    case 0: {
      UnitVector u;
      const json* o = r.as_object(*it, "/controller", {"type", "c", "tau0", "boundary_layer"});
      r.vec2(o, "c", "/controller/c", u.c);
      r.number(o, "tau0", "/controller/tau0", u.tau0);
      r.number(o, "boundary_layer", "/controller/boundary_layer", u.boundary_layer);
      controller = u;
      break;
    }
    case 1: {
      Componentwise u;
      const json* o = r.as_object(*it, "/controller", {"type", "c", "tau0", "boundary_layer"});
      r.vec2(o, "c", "/controller/c", u.c);
      r.vec2(o, "tau0", "/controller/tau0", u.tau0);
      r.vec2(o, "boundary_layer", "/controller/boundary_layer", u.boundary_layer);
      controller = u;
      break;
    }
    case 2: {
      SuperTwisting u;
      const json* o = r.as_object(*it, "/controller", {"type", "c", "k1", "k2"});
      r.vec2(o, "c", "/controller/c", u.c);
      r.vec2(o, "k1", "/controller/k1", u.k1);
      r.vec2(o, "k2", "/controller/k2", u.k2);
      controller = u;
      break;
    }
    case 3: {
      ComputedTorque u;
      const json* o = r.as_object(*it, "/controller", {"type", "kp", "kd"});
      r.vec2(o, "kp", "/controller/kp", u.kp);
      r.vec2(o, "kd", "/controller/kd", u.kd);
      controller = u;
      break;
    }
    default:
      break;
  }
}

void read_simulation(Reader& r, const json& body, Scenario& s) {
  s.simulation.duration = motion_time(s.trajectory);  // default: the whole motion
  const json* o = r.object(body, "simulation", "/simulation",
                           {"duration", "control_period", "substeps", "record_every",
                            "initial_state", "reach_threshold", "chattering_cutoff"});
  r.number(o, "duration", "/simulation/duration", s.simulation.duration);
  r.number(o, "control_period", "/simulation/control_period", s.simulation.control_period);
  r.integer(o, "substeps", "/simulation/substeps", s.simulation.substeps);
  r.integer(o, "record_every", "/simulation/record_every", s.simulation.record_every);
  r.number(o, "reach_threshold", "/simulation/reach_threshold", s.simulation.reach_threshold);
  r.number(o, "chattering_cutoff", "/simulation/chattering_cutoff", s.simulation.chattering_cutoff);
  if (!o) return;
  const json* init = r.object(*o, "initial_state", "/simulation/initial_state", {"q", "dq"});
  if (!init) return;
  Eigen::Vector2d v;
  if (init->contains("q") && r.read_vec2(init->at("q"), "/simulation/initial_state/q", v)) {
    s.simulation.q0 = v;
  }
  if (init->contains("dq") && r.read_vec2(init->at("dq"), "/simulation/initial_state/dq", v)) {
    s.simulation.dq0 = v;
  }
}

// "actuator": {"time_constant": [T1, T2], "delay_periods": d, "rate_limit": [r1, r2] | null}
void read_actuator(Reader& r, const json& body, Actuator& a) {
  const json* o =
      r.object(body, "actuator", "/actuator", {"time_constant", "delay_periods", "rate_limit"});
  r.vec2(o, "time_constant", "/actuator/time_constant", a.time_constant);
  r.integer(o, "delay_periods", "/actuator/delay_periods", a.delay_periods);
  if (!o) return;
  if (const auto it = o->find("rate_limit"); it != o->end() && !it->is_null()) {
    Eigen::Vector2d limit;
    if (r.read_vec2(*it, "/actuator/rate_limit", limit)) a.rate_limit = limit;
  }
}

// noise.seed: a JSON integer >= 0 (4.0 included, as JSON Schema's "integer"), or null. A
// fraction, a negative number or another type is a shape error; an integer above 2^53 is a
// range error (422): here when it came as a double, else from Sensor::validate().
void read_seed(Reader& r, const json* noise, std::optional<std::uint64_t>& out) {
  if (!noise) return;
  const auto it = noise->find("seed");
  if (it == noise->end() || it->is_null()) return;
  const std::string path = "/sensor/noise/seed";
  const auto wrong = [&] {
    r.fail(path, "must be an integer >= 0 or null, got " +
                     (it->is_number() ? it->dump() : json_type_name(*it)));
  };
  if (it->is_number_unsigned()) {
    out = it->get<std::uint64_t>();
  } else if (it->is_number_integer()) {
    const std::int64_t v = it->get<std::int64_t>();
    if (v < 0) return wrong();
    out = static_cast<std::uint64_t>(v);
  } else if (it->is_number_float()) {
    const double v = it->get<double>();
    if (v != std::floor(v) || v < 0.0) return wrong();
    if (v > static_cast<double>(kMaxNoiseSeed)) {
      r.range_errors.push_back({path, "must be an integer in [0, 2^53], got " + it->dump()});
      return;
    }
    out = static_cast<std::uint64_t>(v);
  } else {
    wrong();
  }
}

// "sensor": {"resolution": [r1, r2], "velocity": "exact" | "difference",
//            "velocity_cutoff": f | null, "noise": {"q": [..], "dq": [..], "seed": n | null}}
void read_sensor(Reader& r, const json& body, Sensor& s) {
  const json* o = r.object(body, "sensor", "/sensor",
                           {"resolution", "velocity", "velocity_cutoff", "noise"});
  r.vec2(o, "resolution", "/sensor/resolution", s.resolution);
  const int velocity = r.choice(o, "velocity", "/sensor/velocity", {"exact", "difference"}, 0);
  if (velocity == 1) s.velocity = VelocityEstimate::kDifference;
  if (!o) return;
  if (const auto it = o->find("velocity_cutoff"); it != o->end() && !it->is_null()) {
    if (!it->is_number()) {
      r.fail("/sensor/velocity_cutoff", "must be a number or null, got " + json_type_name(*it));
    } else {
      s.velocity_cutoff = it->get<double>();
    }
  }
  const json* noise = r.object(*o, "noise", "/sensor/noise", {"q", "dq", "seed"});
  r.vec2(noise, "q", "/sensor/noise/q", s.noise.q);
  r.vec2(noise, "dq", "/sensor/noise/dq", s.noise.dq);
  read_seed(r, noise, s.noise.seed);
}

[[noreturn]] void throw_shape_errors(const std::vector<FieldError>& errors) {
  throw ApiError(400, "Invalid request body",
                 std::to_string(errors.size()) + " field" + (errors.size() == 1 ? "" : "s") +
                     " of the request body do not match the schema (see errors)",
                 errors);
}

// Characters as JSON Schema's maxLength counts them: Unicode code points of the UTF-8 text.
std::size_t code_points(const std::string& text) {
  std::size_t n = 0;
  for (const char c : text) n += (static_cast<unsigned char>(c) & 0xC0) != 0x80 ? 1 : 0;
  return n;
}

// + 0.0 turns -0.0 (e.g. q_d'(0) of a path at rest) into 0.0, which reads better.
json vec(const Eigen::Vector2d& v) {
  return json::array({v[0] + 0.0, v[1] + 0.0});
}

const char* elbow_name(Elbow e) {
  return e == Elbow::kUp ? "up" : "down";
}

json optional_number(const std::optional<double>& v) {
  return v ? json(*v) : json(nullptr);
}

// "5 s", or "(0.01, 0) s" when the joints differ.
std::string per_joint(const Eigen::Vector2d& v, const char* unit) {
  const std::string both =
      v[0] == v[1] ? format_number(v[0])
                   : "(" + format_number(v[0]) + ", " + format_number(v[1]) + ")";
  return both + " " + unit;
}

}  // namespace

std::optional<std::string> name_problem(const std::string& name, bool new_name) {
  if (code_points(name) > kMaxNameLength) {
    return "must be at most " + std::to_string(kMaxNameLength) + " characters";
  }
  if (!new_name) return std::nullopt;
  for (std::size_t i = 0; i < name.size(); ++i) {
    const auto c = static_cast<unsigned char>(name[i]);
    // C1 controls U+0080..U+009F are 0xC2 0x80..0x9F in UTF-8.
    const bool c1 = c == 0xC2 && i + 1 < name.size() &&
                    static_cast<unsigned char>(name[i + 1]) >= 0x80 &&
                    static_cast<unsigned char>(name[i + 1]) <= 0x9F;
    if (c < 0x20 || c == 0x7F || c1) {
      char code[16];
      std::snprintf(code, sizeof code, "U+%04X",
                    c1 ? static_cast<unsigned>(static_cast<unsigned char>(name[i + 1])) : c);
      return std::string("must not contain control characters (") + code + " at byte " +
             std::to_string(i) + ")";
    }
  }
  return std::nullopt;
}

std::string pointer_token(const std::string& key) {
  std::string out;
  for (const char c : key) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

std::string json_type_name(const json& v) {
  if (v.is_null()) return "null";
  if (v.is_boolean()) return "a boolean";
  if (v.is_number()) return "a number";
  if (v.is_string()) return "a string";
  if (v.is_array()) return "an array";
  return "an object";
}

JobSpec parse_job_spec(const json& body) {
  Reader r;
  JobSpec spec;
  if (!body.is_object()) {
    throw_shape_errors({{"", "the body must be a JSON object, got " + json_type_name(body)}});
  }
  r.as_object(body, "",
              {"name", "robot", "plant", "trajectory", "controller", "torque_limit", "disturbance",
               "actuator", "sensor", "simulation"});
  if (const auto it = body.find("name"); it != body.end() && !it->is_null()) {
    if (!it->is_string()) {
      r.fail("/name", "must be a string or null, got " + json_type_name(*it));
    } else if (const std::optional<std::string> problem =
                   name_problem(it->get<std::string>(), false)) {
      r.fail("/name", *problem);
    } else {
      spec.name = it->get<std::string>();
    }
  }
  Scenario& s = spec.scenario;
  read_robot(r, body, s.robot);
  const json* plant = r.object(body, "plant", "/plant", {"payload"});
  r.number(plant, "payload", "/plant/payload", s.payload);
  read_trajectory(r, body, s.trajectory);
  read_controller(r, body, s.controller);
  if (const auto it = body.find("torque_limit"); it != body.end() && !it->is_null()) {
    Eigen::Vector2d limit;
    if (r.read_vec2(*it, "/torque_limit", limit)) s.torque_limit = limit;
  }
  const json* d =
      r.object(body, "disturbance", "/disturbance", {"constant", "amplitude", "frequency"});
  r.vec2(d, "constant", "/disturbance/constant", s.disturbance.constant);
  r.vec2(d, "amplitude", "/disturbance/amplitude", s.disturbance.amplitude);
  r.number(d, "frequency", "/disturbance/frequency", s.disturbance.frequency);
  read_actuator(r, body, s.actuator);
  read_sensor(r, body, s.sensor);
  read_simulation(r, body, s);

  if (!r.errors.empty()) throw_shape_errors(r.errors);
  if (!r.range_errors.empty()) {
    throw ApiError(422, "", r.range_errors.front().message, r.range_errors);
  }
  return spec;
}

json parse_body_json(const std::string& text) {
  try {
    // nlohmann rejects NaN and Infinity literals and numbers beyond double range.
    return parse_without_duplicate_keys<json>(text);
  } catch (const DuplicateKey& e) {
    throw ApiError(400, "Invalid request body", std::string(e.what()) + " (at " + e.pointer() + ")",
                   {{e.pointer(), e.what()}});
  } catch (const json::exception& e) {
    // e.what() names the byte offset and the token, not anything internal.
    throw ApiError(400, "Malformed JSON", std::string("the body is not valid JSON: ") + e.what());
  }
}

JobSpec parse_job_spec_text(const std::string& text) {
  JobSpec spec = parse_job_spec(parse_body_json(text));
  // A new job's name (stored ones are read with parse_job_spec(), as they were accepted).
  if (spec.name) {
    if (const std::optional<std::string> problem = name_problem(*spec.name, true)) {
      throw_shape_errors({{"/name", *problem}});
    }
  }
  return spec;
}

void resolve(JobSpec& spec) {
  Scenario& s = spec.scenario;
  s.validate();
  if (!s.simulation.q0 || !s.simulation.dq0) {
    const DesiredState d0 = desired_state(s.robot, s.trajectory, 0.0);
    if (!s.simulation.q0) s.simulation.q0 = d0.q;
    if (!s.simulation.dq0) s.simulation.dq0 = d0.dq;
  }
}

json with_every_section(json job) {
  static const json defaults = to_json(JobSpec{}, IdealSections::kWritten);
  for (const char* section : {"actuator", "sensor"}) {
    if (job.is_object() && !job.contains(section)) job[section] = defaults[section];
  }
  return job;
}

json to_json(const JobSpec& spec, IdealSections ideal) {
  const Scenario& s = spec.scenario;
  json j;
  j["name"] = spec.name ? json(*spec.name) : json(nullptr);
  j["robot"] = {{"m1", s.robot.m1},
                {"m2", s.robot.m2},
                {"l1", s.robot.l1},
                {"l2", s.robot.l2},
                {"friction", vec(s.robot.friction)}};
  j["plant"] = {{"payload", s.payload}};
  if (const auto* c = std::get_if<Circle>(&s.trajectory)) {
    j["trajectory"] = {{"type", "circle"},
                       {"center", vec(c->center)},
                       {"radius", c->radius},
                       {"period", c->period},
                       {"elbow", elbow_name(c->elbow)}};
  } else {
    const auto& l = std::get<Line>(s.trajectory);
    j["trajectory"] = {{"type", "line"},
                       {"start", vec(l.start)},
                       {"end", vec(l.end)},
                       {"duration", l.duration},
                       {"elbow", elbow_name(l.elbow)}};
  }
  if (const auto* u = std::get_if<UnitVector>(&s.controller)) {
    j["controller"] = {{"type", "unit_vector"},
                       {"c", vec(u->c)},
                       {"tau0", u->tau0},
                       {"boundary_layer", u->boundary_layer}};
  } else if (const auto* cw = std::get_if<Componentwise>(&s.controller)) {
    j["controller"] = {{"type", "componentwise"},
                       {"c", vec(cw->c)},
                       {"tau0", vec(cw->tau0)},
                       {"boundary_layer", vec(cw->boundary_layer)}};
  } else if (const auto* st = std::get_if<SuperTwisting>(&s.controller)) {
    j["controller"] = {
        {"type", "super_twisting"}, {"c", vec(st->c)}, {"k1", vec(st->k1)}, {"k2", vec(st->k2)}};
  } else {
    const auto& ct = std::get<ComputedTorque>(s.controller);
    j["controller"] = {{"type", "computed_torque"}, {"kp", vec(ct.kp)}, {"kd", vec(ct.kd)}};
  }
  j["torque_limit"] = s.torque_limit ? vec(*s.torque_limit) : json(nullptr);
  j["disturbance"] = {{"constant", vec(s.disturbance.constant)},
                      {"amplitude", vec(s.disturbance.amplitude)},
                      {"frequency", s.disturbance.frequency}};
  const bool write_ideal = ideal == IdealSections::kWritten;
  const Actuator& a = s.actuator;
  if (write_ideal || !a.ideal()) {
    j["actuator"] = {{"time_constant", vec(a.time_constant)},
                     {"delay_periods", a.delay_periods},
                     {"rate_limit", a.rate_limit ? vec(*a.rate_limit) : json(nullptr)}};
  }
  const Sensor& se = s.sensor;
  if (write_ideal || !se.ideal()) j["sensor"] = {
      {"resolution", vec(se.resolution)},
      {"velocity", se.velocity == VelocityEstimate::kDifference ? "difference" : "exact"},
      {"velocity_cutoff", optional_number(se.velocity_cutoff)},
      {"noise",
       {{"q", vec(se.noise.q)},
        {"dq", vec(se.noise.dq)},
        {"seed", se.noise.seed ? json(*se.noise.seed) : json(nullptr)}}}};
  const SimulationOptions& o = s.simulation;
  json init = json::object();
  if (o.q0) init["q"] = vec(*o.q0);
  if (o.dq0) init["dq"] = vec(*o.dq0);
  j["simulation"] = {{"duration", o.duration},
                     {"control_period", o.control_period},
                     {"substeps", o.substeps},
                     {"record_every", o.record_every},
                     {"initial_state", init},
                     {"reach_threshold", o.reach_threshold},
                     {"chattering_cutoff", o.chattering_cutoff}};
  return j;
}

BoundsRequest parse_bounds_request(const json& body) {
  Reader r;
  BoundsRequest request;
  if (!body.is_object()) {
    throw_shape_errors({{"", "the body must be a JSON object, got " + json_type_name(body)}});
  }
  r.as_object(body, "", {"robot", "trajectory", "xi", "actuator"});
  read_robot(r, body, request.robot);
  read_trajectory(r, body, request.trajectory);
  r.number(&body, "xi", "/xi", request.xi);
  read_actuator(r, body, request.actuator);
  if (!r.errors.empty()) throw_shape_errors(r.errors);
  if (!r.range_errors.empty()) {
    throw ApiError(422, "", r.range_errors.front().message, r.range_errors);
  }
  request.actuator.validate();  // InputError: 422 with its pointer, as resolve()'s
  return request;
}

std::optional<std::string> bounds_assumption(const Actuator& a) {
  if (a.ideal()) return std::nullopt;
  std::vector<std::string> parts;
  if (a.lagged()) parts.push_back("a lag of T = " + per_joint(a.time_constant, "s"));
  if (a.delay_periods > 0) {
    parts.push_back("a delay of " + std::to_string(a.delay_periods) + " control period" +
                    (a.delay_periods == 1 ? "" : "s"));
  }
  if (a.rate_limit) parts.push_back("a rate limit of " + per_joint(*a.rate_limit, "N·m/s"));
  std::string joined;
  for (std::size_t i = 0; i < parts.size(); ++i) {
    joined += (i == 0 ? "" : i + 1 == parts.size() ? " and " : ", ") + parts[i];
  }
  return "tau0_min is the sufficient condition for an ideal actuator (the torque reaches the arm "
         "at once); with " +
         joined + " it is not a guarantee: the loop can chatter or lose the manifold";
}

json to_json(const Bounds& b) {
  return {{"m_plus", b.m_plus},    {"m_minus", b.m_minus}, {"n_plus", b.n_plus},
          {"a_plus", b.a_plus},    {"v_plus", b.v_plus},   {"xi", b.xi},
          {"tau0_min", b.tau0_min}};
}

json to_json(const smcsim::Metrics& m) {
  return {{"rms_joint_error", m.rms_joint_error},
          {"max_joint_error", m.max_joint_error},
          {"rms_ee_error", m.rms_ee_error},
          {"max_ee_error", m.max_ee_error},
          {"final_ee_error", m.final_ee_error},
          {"reaching_time", m.reaching_time ? json(*m.reaching_time) : json(nullptr)},
          {"first_reach_time", m.first_reach_time ? json(*m.first_reach_time) : json(nullptr)},
          {"on_manifold_fraction", m.on_manifold_fraction},
          {"max_abs_tau", m.max_abs_tau},
          {"control_energy", m.control_energy},
          {"torque_variation", m.torque_variation},
          {"rms_torque_rate", m.rms_torque_rate},
          {"chattering_power", m.chattering_power},
          {"chattering_frequency",
           m.chattering_frequency ? json(*m.chattering_frequency) : json(nullptr)},
          {"switching_rate", m.switching_rate},
          {"torque_variation_cmd", m.torque_variation_cmd},
          {"rms_torque_rate_cmd", m.rms_torque_rate_cmd},
          {"chattering_power_cmd", m.chattering_power_cmd},
          {"chattering_frequency_cmd", optional_number(m.chattering_frequency_cmd)}};
}

json to_json(const ChatteringPrediction& p) {
  json joints = json::array();
  for (const std::optional<JointChattering>& joint : p.joints) {
    joints.push_back(joint ? json{{"frequency", joint->frequency},
                                  {"torque_amplitude", joint->torque_amplitude},
                                  {"s_amplitude", joint->s_amplitude}}
                           : json(nullptr));
  }
  return {{"joints", joints}, {"reason", p.reason.empty() ? json(nullptr) : json(p.reason)}};
}

const json& units_json() {
  static const json all = [] {
    json out = json::object();
    for (const auto& table : {std::span<const units::Unit>(units::kMetrics),
                              std::span<const units::Unit>(units::kBounds)}) {
      for (const units::Unit& u : table) out[std::string(u.name)] = std::string(u.unit);
    }
    return out;
  }();
  return all;
}

}  // namespace smcsim::server
