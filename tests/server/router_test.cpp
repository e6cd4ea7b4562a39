#include "api/router.hpp"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "api/problem.hpp"
#include "smcsim/errors.hpp"

namespace smcsim::server {
namespace {

Request get(std::string path, std::string method = "GET") {
  Request r;
  r.method = std::move(method);
  r.path = std::move(path);
  return r;
}

Router make_router(std::vector<std::string>* log = nullptr) {
  Router router;
  router.add("GET", "/v1/jobs/{id}", [](const Request& r) {
    Response out;
    out.body = r.param("id");
    return out;
  });
  router.add("DELETE", "/v1/jobs/{id}", [](const Request&) { return Response{204, "", "", {}, {}}; });
  router.add("GET", "/boom",
             [](const Request&) -> Response { throw std::runtime_error("secret"); });
  router.add("GET", "/input", [](const Request&) -> Response {
    throw smcsim::InputError("/controller/tau0", "must be > 0");
  });
  if (log) router.set_logger([log](const std::string& line) { log->push_back(line); });
  return router;
}

TEST(Router, CapturesPathParameters) {
  const Response r = make_router().dispatch(get("/v1/jobs/abc"));
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.body, "abc");
}

TEST(Router, UnknownPathIsA404Problem) {
  const Response r = make_router().dispatch(get("/v1/nothing"));
  EXPECT_EQ(r.status, 404);
  EXPECT_EQ(r.content_type, "application/problem+json");
  EXPECT_EQ(nlohmann::json::parse(r.body)["status"], 404);
}

TEST(Router, WrongMethodIsA405WithAllow) {
  const Response r = make_router().dispatch(get("/v1/jobs/abc", "PUT"));
  EXPECT_EQ(r.status, 405);
  EXPECT_EQ(r.header("Allow").value_or(""), "DELETE, GET, HEAD");
}

TEST(Router, HandlerExceptionIsAGeneric500ThatLeaksNothing) {
  std::vector<std::string> log;
  const Response r = make_router(&log).dispatch(get("/boom"));
  EXPECT_EQ(r.status, 500);
  EXPECT_EQ(r.body.find("secret"), std::string::npos);
  ASSERT_EQ(log.size(), 1u);
  EXPECT_NE(log[0].find("secret"), std::string::npos);  // the operator still sees it
}

TEST(Router, InputErrorIsA422WithTheFieldPath) {
  const Response r = make_router().dispatch(get("/input"));
  EXPECT_EQ(r.status, 422);
  const auto body = nlohmann::json::parse(r.body);
  EXPECT_EQ(body["errors"][0]["path"], "/controller/tau0");
}

TEST(Router, RouteOfGivesThePatternForMetrics) {
  EXPECT_EQ(make_router().route_of("/v1/jobs/xyz"), "/v1/jobs/{id}");
  EXPECT_EQ(make_router().route_of("/nope"), "unmatched");
}

}  // namespace
}  // namespace smcsim::server
