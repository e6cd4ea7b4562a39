#pragma once
// Request bodies parsed strictly: nlohmann's parser keeps the last of two equal keys of an
// object, so a body that says {"tau0": 30, "tau0": 50} would run with 50 while the client may
// believe 30. The body is parsed as before, then read once more by a SAX handler that refuses a
// second key, with the JSON Pointer of where it stands: two linear passes. (A parser callback
// would do it in one, but nlohmann's callback parser scans each parent container again at every
// object's end, quadratic in a body of many small objects.) Shared by every body the server
// reads (jobs, bounds, sweeps).

#include <cstddef>
#include <cstdint>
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

namespace detail {

// The SAX events of a document, checked for repeated keys. One frame per open container: an
// object's keys so far and its current key, an array's next index; only objects keep a set, so
// deep nesting of arrays costs a few bytes a level.
template <class Json>
class DuplicateKeyCheck final : public nlohmann::json_sax<Json> {
 public:
  using number_integer_t = typename Json::number_integer_t;
  using number_unsigned_t = typename Json::number_unsigned_t;
  using number_float_t = typename Json::number_float_t;
  using string_t = typename Json::string_t;
  using binary_t = typename Json::binary_t;

  bool null() override { return value(); }
  bool boolean(bool) override { return value(); }
  bool number_integer(number_integer_t) override { return value(); }
  bool number_unsigned(number_unsigned_t) override { return value(); }
  bool number_float(number_float_t, const string_t&) override { return value(); }
  bool string(string_t&) override { return value(); }
  bool binary(binary_t&) override { return value(); }
  bool start_object(std::size_t) override {
    frames_.push_back({true, 0, {}});
    keys_.emplace_back();
    return true;
  }
  bool key(string_t& key) override {
    frames_.back().key = key;
    if (!keys_.back().insert(key).second) throw DuplicateKey(pointer(), key);
    return true;
  }
  bool end_object() override {
    frames_.pop_back();
    keys_.pop_back();
    return value();
  }
  bool start_array(std::size_t) override {
    frames_.push_back({false, 0, {}});
    return true;
  }
  bool end_array() override {
    frames_.pop_back();
    return value();
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) override {
    return false;  // the text parsed once already: not reached
  }

 private:
  struct Frame {
    bool object = false;
    std::size_t index = 0;
    std::string key;
  };
  // A value (or a container that ended) moves its array on by one.
  bool value() {
    if (!frames_.empty() && !frames_.back().object) ++frames_.back().index;
    return true;
  }
  std::string pointer() const {
    std::string out;
    for (const Frame& f : frames_) {
      out += '/';
      if (!f.object) {
        out += std::to_string(f.index);
        continue;
      }
      for (const char c : f.key) out += c == '~' ? "~0" : c == '/' ? "~1" : std::string(1, c);
    }
    return out;
  }
  std::vector<Frame> frames_;
  std::vector<std::unordered_set<std::string>> keys_;
};

}  // namespace detail

/// `text` parsed as Json (nlohmann::json or ordered_json); throws Json's parse errors as
/// parse() does, and DuplicateKey for a key repeated within an object.
template <class Json>
Json parse_without_duplicate_keys(const std::string& text) {
  Json parsed = Json::parse(text);
  detail::DuplicateKeyCheck<Json> check;
  Json::sax_parse(text, &check);
  return parsed;
}

}  // namespace smcsim::server
