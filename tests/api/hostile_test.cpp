// Hostile and malformed input: the server answers or closes, never crashes, keeps serving.
#include <gtest/gtest.h>

#include <string>
#include <thread>
#include <vector>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

class Hostile : public ::testing::Test {
 protected:
  void expect_still_serving() {
    const HttpResponse r = http(server_.port(), "GET", "/healthz");
    EXPECT_EQ(r.status, 200) << server_.log();
  }
  TempDir dir_;
  ServerProcess server_{{"--db", dir_.path() + "/smcsim.db"}};
};

TEST_F(Hostile, MalformedHttpIsAnsweredOrClosedNeverFatal) {
  const std::string cases[] = {
      std::string("\x00\x01\x02garbage\r\n\r\n", 14),
      "GET",
      "GET / HTTP/1.1\r\nHost: x",  // truncated: never finishes its headers
      "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
      "Content-Length: 99999999999999999999999\r\n\r\n{}",
      "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
      "Content-Length: -5\r\n\r\n{}",
      "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
      "Content-Length: 100\r\n\r\n{\"name\":",  // shorter than announced, then silence
      "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
      "Transfer-Encoding: chunked\r\n\r\n-5\r\nxx\r\n0\r\n\r\n",
      "GET /" + std::string(20000, 'a') + " HTTP/1.1\r\nHost: x\r\n\r\n",
      "GET / HTTP/1.1\r\nHost: x\r\nX-Long: " + std::string(60000, 'b') + "\r\n\r\n",
  };
  // Truncated requests hold a connection until the 10 s read timeout: send them four at a
  // time (httplib's pool has 8 threads) and check that other clients are served meanwhile.
  constexpr std::size_t kBatch = 4;
  const std::size_t count = std::size(cases);
  for (std::size_t start = 0; start < count; start += kBatch) {
    std::vector<std::string> answers(std::min(kBatch, count - start));
    std::vector<std::thread> senders;
    for (std::size_t i = 0; i < answers.size(); ++i) {
      senders.emplace_back([&, i] {
        answers[i] = http_raw(server_.port(), cases[start + i], std::chrono::seconds(15));
      });
    }
    expect_still_serving();
    for (std::thread& t : senders) t.join();
    for (const std::string& answer : answers) {
      if (answer.empty()) continue;  // closed without an answer: allowed
      EXPECT_TRUE(answer.starts_with("HTTP/1.1 ")) << answer.substr(0, 80);
      EXPECT_EQ(answer.find("what()"), std::string::npos);
    }
    expect_still_serving();
  }
}

TEST_F(Hostile, HostileJsonBodiesAre400) {
  const std::string nested_arrays = std::string(200000, '[') + std::string(200000, ']');
  const std::string nested_objects = [] {
    std::string s;
    for (int i = 0; i < 100000; ++i) s += "{\"a\":";
    s += "1";
    s += std::string(100000, '}');
    return s;
  }();
  for (const std::string& body :
       {nested_arrays, nested_objects, std::string("{\"name\": \"\xff\xfe\"}"),
        std::string("{\"name\": \"a\\ud800\"}"), std::string(R"({"robot": {"m1": 1e99999}})")}) {
    const HttpResponse r = post_job(server_.port(), body);
    EXPECT_EQ(r.status, 400) << r.body.substr(0, 200);
    EXPECT_TRUE(body_json(r).is_object()) << "the problem itself is valid JSON";
  }
  expect_still_serving();
}

TEST_F(Hostile, QuotesAndSqlInNamesAndIdsAreJustText) {
  const std::string name = "x'); DROP TABLE jobs; -- \"quoted\" \\ \u00e9";
  const HttpResponse posted = post_job(server_.port(), json{{"name", name}}.dump());
  ASSERT_EQ(posted.status, 202);
  const std::string id = body_json(posted)["id"];
  EXPECT_EQ(wait_for(server_.port(), id)["name"], name);
  for (const char* bad : {"'%20OR%20'1'='1", "1;DROP%20TABLE%20jobs", "..%2F..%2Fetc%2Fpasswd",
                          "ABCDEF0123456789ABCDEF0123456789", "0123456789abcdef0123456789abcdeg"}) {
    const HttpResponse r = http(server_.port(), "GET", std::string("/v1/jobs/") + bad);
    EXPECT_EQ(r.status, 404) << bad;
  }
  const HttpResponse idem = post_job(server_.port(), "{}", {{"Idempotency-Key", "k' OR '1'='1"}});
  EXPECT_EQ(idem.status, 202);
  EXPECT_EQ(post_job(server_.port(), "{}", {{"Idempotency-Key", "k' OR '1'='1"}}).status, 200);
  EXPECT_EQ(body_json(http(server_.port(), "GET", "/v1/jobs?limit=500"))["jobs"].size(), 2u);
}

TEST_F(Hostile, NoResponseLeaksInternals) {
  for (const HttpResponse& r :
       {http(server_.port(), "GET", "/v1/jobs?cursor=%00"),
        http(server_.port(), "POST", "/v1/jobs", "{"), http(server_.port(), "GET", "/v1/nope"),
        http(server_.port(), "DELETE", "/v1/jobs")}) {
    EXPECT_GE(r.status, 400);
    for (const char* leak : {"/work/", ".cpp", "sqlite", "std::", "what()"}) {
      EXPECT_EQ(r.body.find(leak), std::string::npos) << leak << " in " << r.body;
    }
  }
}

}  // namespace
}  // namespace smcsim::testing
