#pragma once
// Request bodies parsed strictly: nlohmann's parser keeps the last of two equal keys of an
// object, so a body that says {"tau0": 30, "tau0": 50} would run with 50 while the client may
// believe 30. A parser callback that refuses the second key, with the JSON Pointer of where it
// stands, shared by every body the server reads (jobs, bounds, sweeps).

#include <cstddef>
#include <stdexcept>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

namespace smcsim::server {

/// A key given twice in one object of a body; `pointer` is the JSON Pointer of the second.
class DuplicateKey : public std::runtime_error {
 public:
  DuplicateKey(std::string pointer, const std::string& key)
      : std::runtime_error("the key '" + key + "' appears twice in one object"),
        pointer_(std::move(pointer)) {}
  [[nodiscard]] const std::string& pointer() const { return pointer_; }

 private:
  std::string pointer_;
};

/// `text` parsed as Json (nlohmann::json or ordered_json); throws Json's parse errors as
/// parse() does, and DuplicateKey for a key repeated within an object.
template <class Json>
Json parse_without_duplicate_keys(const std::string& text) {
  // One frame per open container: an object's keys so far and its current key, an array's
  // next index. Only objects keep a set, so deep nesting of arrays costs 16 bytes a level.
  struct Frame {
    bool object = false;
    std::size_t index = 0;
    std::string key;
  };
  std::vector<Frame> frames;
  std::vector<std::unordered_set<std::string>> keys;
  const auto pointer = [&] {
    std::string out;
    for (const Frame& f : frames) {
      out += '/';
      if (!f.object) {
        out += std::to_string(f.index);
        continue;
      }
      for (const char c : f.key) out += c == '~' ? "~0" : c == '/' ? "~1" : std::string(1, c);
    }
    return out;
  };
  const auto next_in_array = [&] {
    if (!frames.empty() && !frames.back().object) ++frames.back().index;
  };
  using Event = typename Json::parse_event_t;
  const auto callback = [&](int, Event event, Json& parsed) {
    switch (event) {
      case Event::object_start:
        frames.push_back({true, 0, {}});
        keys.emplace_back();
        break;
      case Event::array_start:
        frames.push_back({false, 0, {}});
        break;
      case Event::key: {
        const std::string key = parsed.template get<std::string>();
        frames.back().key = key;
        if (!keys.back().insert(key).second) throw DuplicateKey(pointer(), key);
        break;
      }
      case Event::object_end:
        frames.pop_back();
        keys.pop_back();
        next_in_array();
        break;
      case Event::array_end:
        frames.pop_back();
        next_in_array();
        break;
      case Event::value:
        next_in_array();
        break;
    }
    return true;
  };
  return Json::parse(text, callback);
}

}  // namespace smcsim::server
