// Input the server used to read loosely (issue 27's "strict input"): a key given twice, a query
// pair with a second '=', bounds that overflow, control characters in names, and grid or random
// pointers that overlap. Each is refused with its status and field, and nothing is stored.
#include <gtest/gtest.h>

#include <string>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

class StrictInput : public ::testing::Test {
 protected:
  void SetUp() override {
    server_ = std::make_unique<ServerProcess>(
        std::vector<std::string>{"--db", dir_.path() + "/smcsim.db"});
  }
  int port() const { return server_->port(); }
  // The status and the first error's path of a request.
  std::pair<int, std::string> refusal(const std::string& method, const std::string& target,
                                      const std::string& body = "") {
    const HttpResponse r = http(port(), method, target, body);
    const json problem = json::parse(r.body, nullptr, false);
    std::string path = "<none>";
    if (problem.is_object() && problem.contains("errors") && !problem["errors"].empty()) {
      path = problem["errors"][0].value("path", "<none>");
    }
    return {r.status, path};
  }
  std::size_t stored_jobs() {
    return body_json(http(port(), "GET", "/v1/jobs?limit=100"))["jobs"].size();
  }
  std::size_t stored_sweeps() {
    return body_json(http(port(), "GET", "/v1/sweeps?limit=100"))["sweeps"].size();
  }

  TempDir dir_;
  std::unique_ptr<ServerProcess> server_;
};

using Refusal = std::pair<int, std::string>;

TEST_F(StrictInput, AKeyGivenTwiceIsA400NamingItOnEveryBody) {
  EXPECT_EQ(refusal("POST", "/v1/jobs",
                    R"({"controller": {"tau0": 30, "tau0": 50}})"),
            Refusal(400, "/controller/tau0"));
  EXPECT_EQ(refusal("POST", "/v1/sweeps",
                    R"({"mode": "grid", "vary": {"/controller/tau0": [30, 40]},
                        "mode": "grid"})"),
            Refusal(400, "/mode"));
  EXPECT_EQ(refusal("POST", "/v1/bounds", R"({"robot": {"m1": 2, "m1": 3}})"),
            Refusal(400, "/robot/m1"));
  EXPECT_EQ(stored_jobs(), 0u);
  EXPECT_EQ(stored_sweeps(), 0u);
}

TEST_F(StrictInput, AQueryPairWithASecondEqualsSignIsA400NamingTheParameter) {
  EXPECT_EQ(refusal("GET", "/v1/jobs?limit=abc=2"), Refusal(400, "/limit"));
  EXPECT_EQ(refusal("GET", "/v1/jobs?cursor=1%20OR%201=1"), Refusal(400, "/cursor"));
  // httplib reads "limit==2" as limit = 2 (200 before): a second '=' is refused, not guessed.
  EXPECT_EQ(refusal("GET", "/v1/jobs?limit==2"), Refusal(400, "/limit"));
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?limit=2").status, 200);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?limit=2&status=queued").status, 200);
}

TEST_F(StrictInput, BoundsThatOverflowAreA422NamingTheField) {
  EXPECT_EQ(refusal("POST", "/v1/bounds", R"({"robot": {"m1": 1e308, "m2": 1e308}})"),
            Refusal(422, "/robot/m1"));
  EXPECT_EQ(refusal("POST", "/v1/bounds", R"({"robot": {"m2": 1e308}})"),
            Refusal(422, "/robot/m2"));
  // m_plus is finite, but m_minus = mean - radius cancels to 0 at this scale: no bound.
  EXPECT_EQ(refusal("POST", "/v1/bounds", R"({"robot": {"m1": 1e306}})"),
            Refusal(422, "/robot/m1"));
  EXPECT_EQ(http(port(), "POST", "/v1/bounds", "{}").status, 200);
}

TEST_F(StrictInput, ControlCharactersInANameAreA400) {
  EXPECT_EQ(refusal("POST", "/v1/jobs", R"({"name": "a\u0000b"})"), Refusal(400, "/name"));
  EXPECT_EQ(refusal("POST", "/v1/jobs", R"({"name": "line\nforged"})"), Refusal(400, "/name"));
  EXPECT_EQ(refusal("POST", "/v1/jobs", R"({"name": "c1\u0085"})"), Refusal(400, "/name"));
  EXPECT_EQ(refusal("POST", "/v1/sweeps",
                    R"({"name": "s\u001b[31m", "mode": "grid", "vary": {"/controller/tau0": [30]}})"),
            Refusal(400, "/name"));
  EXPECT_EQ(stored_jobs(), 0u);
  EXPECT_EQ(stored_sweeps(), 0u);
  EXPECT_EQ(post_job(port(), R"({"name": "tabs are not names \u00e9 but accents are"})").status,
            202);
}

TEST_F(StrictInput, OverlappingPointersInAGridOrADrawAreA422) {
  // The issue's case: both points reported their tau0, both ran tau0 = 50.
  EXPECT_EQ(refusal("POST", "/v1/sweeps", R"({"mode": "grid", "vary": {
                      "/controller/tau0": [30, 40], "/controller": [{"type": "unit_vector"}]}})"),
            Refusal(422, "/vary/~1controller"));
  EXPECT_EQ(refusal("POST", "/v1/sweeps", R"({"mode": "random", "samples": 2, "seed": 1,
                      "draw": {"/controller/c/0": {"uniform": [5, 10]},
                               "/controller/c": {"uniform": [[5, 5], [10, 10]]}}})"),
            Refusal(422, "/draw/~1controller~1c"));
  EXPECT_EQ(stored_sweeps(), 0u);
  // Siblings are not an overlap.
  EXPECT_EQ(http(port(), "POST", "/v1/sweeps", R"({"mode": "grid", "vary": {
              "/controller/c/0": [5, 10], "/controller/c/1": [5],
              "/simulation/duration": [0.1]}})").status, 202);
}

}  // namespace
}  // namespace smcsim::testing
