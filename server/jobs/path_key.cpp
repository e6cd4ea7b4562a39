#include "jobs/path_key.hpp"

#include <type_traits>
#include <variant>

namespace smcsim::server {

std::string path_key(const ArmModel& r, const Trajectory& trajectory) {
  std::string key;
  for (const double v : {r.m1, r.m2, r.l1, r.l2, r.friction[0], r.friction[1]}) {
    append_bits(key, v);
  }
  key += static_cast<char>(trajectory.index());
  std::visit(
      [&key](const auto& path) {
        using Path = std::decay_t<decltype(path)>;
        if constexpr (std::is_same_v<Path, Circle>) {
          for (const double v : {path.center[0], path.center[1], path.radius, path.period}) {
            append_bits(key, v);
          }
        } else {
          for (const double v :
               {path.start[0], path.start[1], path.end[0], path.end[1], path.duration}) {
            append_bits(key, v);
          }
        }
        key += static_cast<char>(path.elbow);
      },
      trajectory);
  return key;
}

}  // namespace smcsim::server
