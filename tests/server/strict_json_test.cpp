// Bodies parsed strictly: a key given twice in one object is refused with the JSON Pointer of
// the second, wherever it stands; everything else parses as nlohmann's parser does.
#include "jobs/strict_json.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <string>

namespace smcsim::server {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

std::string duplicate_at(const std::string& text) {
  try {
    parse_without_duplicate_keys<json>(text);
  } catch (const DuplicateKey& e) {
    return e.pointer();
  }
  return "<accepted>";
}

TEST(StrictJson, ARepeatedKeyIsNamedByItsPointer) {
  EXPECT_EQ(duplicate_at(R"({"name": "a", "name": "b"})"), "/name");
  EXPECT_EQ(duplicate_at(R"({"controller": {"tau0": 30, "c": [1, 2], "tau0": 50}})"),
            "/controller/tau0");
  // Inside arrays, after nested containers and values: the indices count every element.
  EXPECT_EQ(duplicate_at(R"({"a": [1, [2, 3], {"x": 1}, {"y": 1, "y": 2}]})"), "/a/3/y");
  EXPECT_EQ(duplicate_at(R"([{}, [], {"k": {"a/b": 1, "a/b": 2}}])"), "/2/k/a~1b");
  EXPECT_EQ(duplicate_at(R"({"t~": 1, "t~": 2})"), "/t~0");
}

TEST(StrictJson, EqualKeysInDifferentObjectsAreFine) {
  EXPECT_EQ(duplicate_at(R"({"a": {"x": 1}, "b": {"x": 1}, "x": [{"x": 1}, {"x": 2}]})"),
            "<accepted>");
  const ordered_json kept =
      parse_without_duplicate_keys<ordered_json>(R"({"z": 1, "a": {"y": [1, 2]}})");
  EXPECT_EQ(kept.dump(), R"({"z":1,"a":{"y":[1,2]}})") << "order and values as parsed";
}

TEST(StrictJson, MalformedTextIsStillTheParsersError) {
  EXPECT_THROW(parse_without_duplicate_keys<json>(R"({"a": )"), json::parse_error);
  EXPECT_THROW(parse_without_duplicate_keys<json>("NaN"), json::parse_error);
}

TEST(StrictJson, ManySmallObjectsCostLinearTime) {
  // 1 MiB of [{},{},...]: about 350,000 objects. nlohmann's callback parser scans the parent
  // array at every object's end (quadratic: minutes); two linear passes take milliseconds. The
  // bound is generous (sanitizer builds, shared cores) and still far below the quadratic cost.
  std::string many = "[";
  while (many.size() < (1u << 20)) many += "{},";
  many.back() = ']';
  const auto start = std::chrono::steady_clock::now();
  EXPECT_NO_THROW(parse_without_duplicate_keys<json>(many));
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(20));
}

TEST(StrictJson, DeepNestingParsesWithoutRecursion) {
  // 100,000 levels of arrays: the frames are a vector, not the stack.
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  EXPECT_NO_THROW(parse_without_duplicate_keys<json>(deep));
}

}  // namespace
}  // namespace smcsim::server
