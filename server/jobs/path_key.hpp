#pragma once
// The exact bit patterns of a nominal arm and a trajectory, as a map key: the caches of what
// depends on them alone (bounds, desired paths) give bit-identical results for equal keys.

#include <cstring>
#include <string>

#include "smcsim/arm.hpp"
#include "smcsim/trajectory.hpp"

namespace smcsim::server {

/// Appends the bytes of `value` (a double, an integer) to `key`.
template <class T>
void append_bits(std::string& key, const T& value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  key.append(bytes, sizeof(T));
}

/// Every field of the arm, the trajectory's kind, every field of it and its elbow.
std::string path_key(const ArmModel& robot, const Trajectory& trajectory);

}  // namespace smcsim::server
