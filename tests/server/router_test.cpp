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

TEST(Router, QueryParametersARouteDoesNotTakeAre400NamingEachAndListingTheAccepted) {
  Router router;
  router.add("GET", "/v1/jobs", [](const Request&) { return Response{}; }, {"status", "limit"});
  router.add("GET", "/v1/jobs/{id}", [](const Request&) { return Response{}; });
  Request ok = get("/v1/jobs");
  ok.query = {{"status", "failed"}, {"limit", "2"}};
  EXPECT_EQ(router.dispatch(ok).status, 200);

  Request misspelt = get("/v1/jobs");
  misspelt.query = {{"stauts", "failed"}, {"limit", "2"}, {"widht", "3"}};
  const Response r = router.dispatch(misspelt);
  EXPECT_EQ(r.status, 400);
  const nlohmann::json body = nlohmann::json::parse(r.body);
  ASSERT_EQ(body["errors"].size(), 2u);
  EXPECT_EQ(body["errors"][0]["path"], "/stauts");
  EXPECT_EQ(body["errors"][1]["path"], "/widht");
  EXPECT_NE(body["errors"][0]["message"].get<std::string>().find("accepted: status, limit"),
            std::string::npos);

  Request twice = get("/v1/jobs");
  twice.query = {{"limit", "2"}, {"limit", "3"}};
  const nlohmann::json again = nlohmann::json::parse(router.dispatch(twice).body);
  EXPECT_EQ(again["status"], 400);
  EXPECT_EQ(again["errors"][0]["message"], "given more than once");

  Request none = get("/v1/jobs/abc");
  none.query = {{"verbose", "1"}};
  const nlohmann::json takes_none = nlohmann::json::parse(router.dispatch(none).body);
  EXPECT_NE(takes_none["detail"].get<std::string>().find("takes no query parameters"),
            std::string::npos);
}

TEST(Router, RouteOfGivesThePatternForMetrics) {
  EXPECT_EQ(make_router().route_of("/v1/jobs/xyz"), "/v1/jobs/{id}");
  EXPECT_EQ(make_router().route_of("/nope"), "unmatched");
}

}  // namespace
}  // namespace smcsim::server
