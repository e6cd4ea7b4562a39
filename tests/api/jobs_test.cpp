// The job API end to end: the real binary on a free loopback port with a temporary database.
#include <gtest/gtest.h>

#include <atomic>
#include <functional>
#include <map>
#include <mutex>
#include <regex>
#include <set>
#include <sstream>
#include <thread>
#include <vector>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

class JobsApi : public ::testing::Test {
 protected:
  void SetUp() override { server_ = std::make_unique<ServerProcess>(args()); }
  virtual std::vector<std::string> args() { return {"--db", dir_.path() + "/smcsim.db"}; }
  int port() const { return server_->port(); }

  TempDir dir_;
  std::unique_ptr<ServerProcess> server_;
};

TEST_F(JobsApi, PaperJobIsAcceptedRunsAndReportsMetricsAndBounds) {
  const HttpResponse posted = post_job(port(), R"({"name": "paper"})");
  ASSERT_EQ(posted.status, 202) << posted.body;
  const json job = body_json(posted);
  const std::string id = job["id"];
  EXPECT_EQ(posted.header("location"), "/v1/jobs/" + id);
  EXPECT_EQ(posted.header("retry-after"), "1");
  EXPECT_EQ(job["name"], "paper");
  EXPECT_EQ(job["status"], "queued");
  // The stored spec is fully resolved: defaults and the initial state are written out.
  EXPECT_EQ(job["spec"]["controller"]["tau0"], 50.0);
  EXPECT_EQ(job["spec"]["simulation"]["duration"], 5.0);
  EXPECT_TRUE(job["spec"]["simulation"]["initial_state"].contains("q"));

  const json done = wait_for(port(), id);
  ASSERT_EQ(done["status"], "succeeded") << done.dump();
  EXPECT_EQ(done["progress"], 1.0);
  EXPECT_EQ(done["samples"], 5001);
  EXPECT_LT(done["metrics"]["rms_ee_error"].get<double>(), 5e-3);  // measured 1.2 mm
  EXPECT_NEAR(done["bounds"]["tau0_min"].get<double>(), 137.5, 0.1);
  // Every number of metrics and bounds has its unit in `units`, and nothing else is there.
  std::set<std::string> keys;
  for (const char* part : {"metrics", "bounds"}) {
    for (const auto& [key, value] : done[part].items()) {
      keys.insert(key);
      EXPECT_TRUE(done["units"].contains(key)) << key;
    }
  }
  EXPECT_EQ(done["units"].size(), keys.size());
  EXPECT_EQ(done["units"]["rms_ee_error"], "m");
  EXPECT_EQ(done["units"]["reaching_time"], "s");
  EXPECT_EQ(done["units"]["on_manifold_fraction"], "1");
  EXPECT_EQ(done["units"]["tau0_min"], "N·m");
  EXPECT_EQ(done["units"]["m_plus"], "kg·m²");
  EXPECT_EQ(job["units"], done["units"]);  // the same while queued
  EXPECT_TRUE(done["started_at"].is_string());
  EXPECT_TRUE(done["finished_at"].get<std::string>().ends_with("Z"));
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id).header("retry-after"), "");
}

TEST_F(JobsApi, TraceAsJsonAndCsvAgreeAndChannelsSelect) {
  const std::string id = submit(port(), kQuickJob);
  ASSERT_EQ(wait_for(port(), id)["status"], "succeeded");
  const HttpResponse r = http(port(), "GET", "/v1/jobs/" + id + "/trace");
  ASSERT_EQ(r.status, 200);
  const json trace = body_json(r);
  EXPECT_EQ(trace["job"], id);
  EXPECT_EQ(trace["samples"], 501);
  ASSERT_EQ(trace["channels"].size(), 17u);
  EXPECT_EQ(trace["channels"]["t"].size(), 501u);
  EXPECT_EQ(trace["channels"]["t"].back(), 0.5);
  // Every channel's unit beside it.
  ASSERT_EQ(trace["units"].size(), 17u);
  EXPECT_EQ(trace["units"]["t"], "s");
  EXPECT_EQ(trace["units"]["q1"], "rad");
  EXPECT_EQ(trace["units"]["dq2"], "rad/s");
  EXPECT_EQ(trace["units"]["tau1"], "N·m");
  EXPECT_EQ(trace["units"]["xd"], "m");

  const HttpResponse csv =
      http(port(), "GET", "/v1/jobs/" + id + "/trace?format=csv&channels=t,tau1");
  ASSERT_EQ(csv.status, 200);
  EXPECT_TRUE(csv.header("content-type").starts_with("text/csv"));
  std::istringstream lines(csv.body);
  std::string line;
  std::getline(lines, line);
  EXPECT_EQ(line, "t_s,tau1_N_m");  // each column's unit after its name
  std::size_t rows = 0;
  while (std::getline(lines, line)) {
    const auto comma = line.find(',');
    // Shortest round-trip text: reading it back gives the very same double as the JSON.
    EXPECT_EQ(std::stod(line.substr(comma + 1)), trace["channels"]["tau1"][rows].get<double>());
    ++rows;
  }
  EXPECT_EQ(rows, 501u);
  const HttpResponse accept =
      http(port(), "GET", "/v1/jobs/" + id + "/trace?channels=q1", "", {{"Accept", "text/csv"}});
  EXPECT_TRUE(accept.body.starts_with("q1_rad\n")) << accept.body.substr(0, 50);
  const HttpResponse all = http(port(), "GET", "/v1/jobs/" + id + "/trace?format=csv");
  EXPECT_TRUE(
      all.body.starts_with("t_s,q1_rad,q2_rad,dq1_rad_per_s,dq2_rad_per_s,qd1_rad,qd2_rad,"
                           "dqd1_rad_per_s,dqd2_rad_per_s,s1_rad_per_s,s2_rad_per_s,"
                           "tau1_N_m,tau2_N_m,x_m,y_m,xd_m,yd_m\n"))
      << all.body.substr(0, 200);

  const HttpResponse bad = http(port(), "GET", "/v1/jobs/" + id + "/trace?channels=t,bogus");
  EXPECT_EQ(bad.status, 400);
  EXPECT_NE(bad.body.find("bogus"), std::string::npos);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/trace?format=xml").status, 400);
}

TEST_F(JobsApi, LinksNameTheTraceEveryPlotAndTheReportAndEachAnswers) {
  const std::string id = submit(port(), kQuickJob);
  const json job = wait_for(port(), id);
  ASSERT_EQ(job["status"], "succeeded");
  const std::string self = "/v1/jobs/" + id;
  const json& links = job["links"];
  EXPECT_EQ(links["self"], self);
  EXPECT_EQ(links["report"], self + "/report");
  // Every plot kind there is: the ones a 404 for an unknown kind lists.
  const std::string unknown = body_json(http(port(), "GET", self + "/plots/nope.svg"))["detail"];
  std::size_t kinds = 0;
  for (const auto& [kind, href] : links["plots"].items()) {
    EXPECT_EQ(href, self + "/plots/" + kind + ".svg");
    EXPECT_NE(unknown.find(kind), std::string::npos) << kind << " is not a plot: " << unknown;
    ++kinds;
  }
  EXPECT_EQ(kinds, static_cast<std::size_t>(std::count(unknown.begin(), unknown.end(), ',') + 1))
      << unknown;
  for (const char* name : {"self", "trace", "trace_csv", "report"}) {
    EXPECT_EQ(http(port(), "GET", links[name].get<std::string>()).status, 200) << name;
  }
  for (const auto& [kind, href] : links["plots"].items()) {
    const HttpResponse plot = http(port(), "GET", href.get<std::string>());
    EXPECT_EQ(plot.status, 200) << kind;
    EXPECT_EQ(plot.header("content-type"), "image/svg+xml") << kind;
  }
}

TEST_F(JobsApi, ShapeErrorsAre400ListingEveryField) {
  const HttpResponse r = post_job(
      port(),
      R"({"robot": {"mass": 3}, "controller": {"tau_0": 20}, "simulation": {"substeps": "4"}})");
  EXPECT_EQ(r.status, 400);
  EXPECT_EQ(r.header("content-type"), "application/problem+json");
  const json p = body_json(r);
  EXPECT_EQ(p["status"], 400);
  std::set<std::string> paths;
  for (const json& e : p["errors"]) paths.insert(e["path"]);
  EXPECT_EQ(paths,
            (std::set<std::string>{"/robot/mass", "/controller/tau_0", "/simulation/substeps"}));
}

TEST_F(JobsApi, ImpossibleValuesAre422WithTheFieldAndTheNumbers) {
  const auto problem = [&](const std::string& body) {
    const HttpResponse r = post_job(port(), body);
    EXPECT_EQ(r.status, 422) << body << " -> " << r.body;
    return body_json(r);
  };
  EXPECT_EQ(problem(R"({"robot": {"m1": 0}})")["errors"][0]["path"], "/robot/m1");
  const json far = problem(R"({"trajectory": {"center": [2, 2]}})");
  EXPECT_EQ(far["errors"][0]["path"], "/trajectory");
  EXPECT_NE(far["detail"].get<std::string>().find("t = "), std::string::npos);
  const json big = problem(R"({"simulation": {"duration": 3000}})");
  EXPECT_NE(big["detail"].get<std::string>().find("2000000"), std::string::npos) << big.dump();
  const json samples = problem(R"({"simulation": {"duration": 1500, "control_period": 0.001}})");
  EXPECT_NE(samples["detail"].get<std::string>().find("1000000"), std::string::npos)
      << samples.dump();
}

TEST_F(JobsApi, NonFiniteAndMalformedBodiesAre400) {
  for (const char* body : {R"({"robot": {"m1": NaN}})", R"({"robot": {"m1": Infinity}})",
                           R"({"robot": {"m1": 1e999}})", "{\"name\": \"a", "[]"}) {
    const HttpResponse r = post_job(port(), body);
    EXPECT_EQ(r.status, 400) << body;
    EXPECT_EQ(body_json(r)["status"], 400) << r.body;
  }
}

TEST_F(JobsApi, TransportErrorsAre404405411413And415) {
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/0123456789abcdef0123456789abcdef").status, 404);
  EXPECT_EQ(http(port(), "GET", "/v1/nothing").status, 404);
  const HttpResponse put = http(port(), "PUT", "/v1/jobs", "{}");
  EXPECT_EQ(put.status, 405);
  EXPECT_NE(put.header("allow").find("POST"), std::string::npos);
  EXPECT_EQ(post_job(port(), "{}", {{"Content-Type", "text/plain"}}).status, 415);
  EXPECT_EQ(post_job(port(), "{}", {{"Content-Encoding", "gzip"}}).status, 415);
  const std::string chunked =
      http_raw(port(),
               "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\n"
               "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n2\r\n{}\r\n0\r\n\r\n");
  EXPECT_TRUE(chunked.starts_with("HTTP/1.1 411")) << chunked.substr(0, 100);
  const std::string huge(2 * 1024 * 1024, ' ');
  EXPECT_EQ(post_job(port(), "{\"name\": \"x\"}" + huge).status, 413);
  EXPECT_EQ(http(port(), "GET", "/healthz").status, 200);  // still serving
}

TEST_F(JobsApi, IdempotencyKeyReplaysTheSameJobAndRejectsAnotherBody) {
  const HttpResponse first = post_job(port(), kQuickJob, {{"Idempotency-Key", "abc"}});
  ASSERT_EQ(first.status, 202);
  const HttpResponse again = post_job(port(), kQuickJob, {{"Idempotency-Key", "abc"}});
  EXPECT_EQ(again.status, 200);
  EXPECT_EQ(body_json(again)["id"], body_json(first)["id"]);
  EXPECT_EQ(again.header("location"), first.header("location"));
  const HttpResponse other = post_job(port(), R"({"name": "other"})", {{"Idempotency-Key", "abc"}});
  EXPECT_EQ(other.status, 422);
  const json list = body_json(http(port(), "GET", "/v1/jobs"));
  EXPECT_EQ(list["jobs"].size(), 1u);
}

TEST_F(JobsApi, ListPagesNewestFirstWithACursor) {
  std::vector<std::string> ids;
  for (int i = 0; i < 5; ++i) ids.push_back(submit(port(), kQuickJob));
  std::vector<std::string> seen;
  std::string target = "/v1/jobs?limit=2";
  for (int page = 0; page < 5; ++page) {
    const json body = body_json(http(port(), "GET", target));
    for (const json& j : body["jobs"]) seen.push_back(j["id"]);
    if (!body.contains("next_cursor")) break;
    target = "/v1/jobs?limit=2&cursor=" + body["next_cursor"].get<std::string>();
  }
  EXPECT_EQ(seen, std::vector<std::string>(ids.rbegin(), ids.rend()));
  for (const std::string& id : ids) wait_for(port(), id);
  EXPECT_EQ(body_json(http(port(), "GET", "/v1/jobs?status=succeeded"))["jobs"].size(), 5u);
  EXPECT_EQ(body_json(http(port(), "GET", "/v1/jobs?status=queued"))["jobs"].size(), 0u);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?status=done").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?limit=0").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?cursor=xyz").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?limit=500").status, 200);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?limit=501").status, 400);  // refused, not clamped
  // A misspelt parameter is refused, naming it and what the route takes, not ignored (which
  // listed every job for ?stauts=failed).
  const HttpResponse misspelt = http(port(), "GET", "/v1/jobs?stauts=failed");
  EXPECT_EQ(misspelt.status, 400);
  const json problem = body_json(misspelt);
  ASSERT_EQ(problem["errors"].size(), 1u);
  EXPECT_EQ(problem["errors"][0]["path"], "/stauts");
  EXPECT_NE(problem["errors"][0]["message"].get<std::string>().find("status, limit, cursor"),
            std::string::npos);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs?limit=2&limit=3").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + ids[0] + "?wide=1").status, 400);
}

TEST_F(JobsApi, CancelStopsARunningJobAndAQueuedOneAndDeleteRemovesFinishedOnes) {
  const std::string long_id = submit(port(), kLongJob);
  ASSERT_EQ(wait_for(port(), long_id, {"running"})["status"], "running");
  const HttpResponse trace = http(port(), "GET", "/v1/jobs/" + long_id + "/trace");
  EXPECT_EQ(trace.status, 409);
  EXPECT_NE(trace.body.find("running"), std::string::npos);

  const HttpResponse cancel = http(port(), "DELETE", "/v1/jobs/" + long_id);
  EXPECT_EQ(cancel.status, 202);
  const json canceled =
      wait_for(port(), long_id, {"canceled", "succeeded", "failed"}, std::chrono::seconds(10));
  EXPECT_EQ(canceled["status"], "canceled");
  EXPECT_LT(canceled["progress"].get<double>(), 1.0);

  const HttpResponse deleted = http(port(), "DELETE", "/v1/jobs/" + long_id);
  EXPECT_EQ(deleted.status, 204);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + long_id).status, 404);
  EXPECT_EQ(http(port(), "DELETE", "/v1/jobs/" + long_id).status, 404);
}

class JobsApiOneWorker : public JobsApi {
 protected:
  std::vector<std::string> args() override {
    return {"--db", dir_.path() + "/smcsim.db", "--workers", "1", "--queue-limit", "2"};
  }
};

TEST_F(JobsApiOneWorker, AQueuedJobIsCanceledAtOnceAndAFullQueueIs503) {
  const std::string long_id = submit(port(), kLongJob);
  ASSERT_EQ(wait_for(port(), long_id, {"running"})["status"], "running");
  const std::string queued = submit(port(), kQuickJob);
  submit(port(), kQuickJob);
  const HttpResponse full = post_job(port(), kQuickJob);
  EXPECT_EQ(full.status, 503);
  EXPECT_FALSE(full.header("retry-after").empty());

  const HttpResponse cancel = http(port(), "DELETE", "/v1/jobs/" + queued);
  EXPECT_EQ(cancel.status, 200);
  EXPECT_EQ(body_json(cancel)["status"], "canceled");
  EXPECT_EQ(http(port(), "DELETE", "/v1/jobs/" + long_id).status, 202);
  EXPECT_EQ(wait_for(port(), long_id)["status"], "canceled");
}

TEST_F(JobsApiOneWorker, ConcurrentPostsNeverPassTheQueueLimit) {
  // The worker is busy with the long job, so nothing leaves the queue (limit 2) meanwhile.
  const std::string long_id = submit(port(), kLongJob);
  ASSERT_EQ(wait_for(port(), long_id, {"running"})["status"], "running");
  std::mutex mutex;
  std::map<int, int> statuses;
  std::string refusals;
  std::vector<std::thread> posters;
  for (int t = 0; t < 8; ++t) {
    posters.emplace_back([&] {
      for (int i = 0; i < 5; ++i) {
        const HttpResponse r = post_job(port(), kQuickJob);
        std::lock_guard lock(mutex);
        ++statuses[r.status];
        if (r.status != 202 && r.status != 503) refusals += r.body.substr(0, 300) + "\n";
      }
    });
  }
  for (std::thread& t : posters) t.join();
  EXPECT_EQ(statuses[202], 2) << refusals;
  EXPECT_EQ(statuses[503], 38) << refusals;
  EXPECT_EQ(get_job(port(), long_id)["status"], "running");
  EXPECT_EQ(http(port(), "DELETE", "/v1/jobs/" + long_id).status, 202);
}

TEST_F(JobsApiOneWorker, TwoQueuedJobsOfOneShapeRunTogetherAndEachIsTheJobAlone) {
  // Both wait behind the long job (another substeps: never paired with them), so the worker
  // takes them together once it is canceled: the short one, posted second, is stored while
  // the 5 s one still runs beside it.
  const char* const kPaper = R"({"name": "paper"})";
  const std::string long_id = submit(port(), kLongJob);
  ASSERT_EQ(wait_for(port(), long_id, {"running"})["status"], "running");
  const std::string paper_id = submit(port(), kPaper);
  const std::string quick_id = submit(port(), kQuickJob);
  EXPECT_EQ(http(port(), "DELETE", "/v1/jobs/" + long_id).status, 202);
  const json quick = wait_for(port(), quick_id);
  ASSERT_EQ(quick["status"], "succeeded");
  const json paper = wait_for(port(), paper_id);
  ASSERT_EQ(paper["status"], "succeeded");
  // One after the other, the quick one would have finished seconds after the paper one.
  EXPECT_LT(quick["finished_at"].get<std::string>(), paper["finished_at"].get<std::string>());
  // The same two jobs, each alone on the idle worker: the same metrics, digit for digit (the
  // lanes are bit for bit the scalar run), and the same trace.
  for (const auto& [id, body] : {std::pair{paper_id, kPaper}, std::pair{quick_id, kQuickJob}}) {
    const std::string alone = submit(port(), body);
    ASSERT_EQ(wait_for(port(), alone)["status"], "succeeded");
    EXPECT_EQ(get_job(port(), alone)["metrics"].dump(), get_job(port(), id)["metrics"].dump());
    EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + alone + "/trace?format=csv").body,
              http(port(), "GET", "/v1/jobs/" + id + "/trace?format=csv").body);
  }
}

class JobsApiWithToken : public JobsApi {
 protected:
  std::vector<std::string> args() override {
    return {"--db", dir_.path() + "/smcsim.db", "--token", "s3cret"};
  }
};

class JobsApiWithTokenReads : public JobsApi {
 protected:
  std::vector<std::string> args() override {
    return {"--db", dir_.path() + "/smcsim.db", "--token", "s3cret", "--token-reads", "on"};
  }
};

TEST_F(JobsApiWithTokenReads, EveryRouteButTheHealthProbesNeedsTheToken) {
  const std::map<std::string, std::string> auth = {{"Authorization", "Bearer s3cret"}};
  const HttpResponse ok = post_job(port(), kQuickJob, auth);
  ASSERT_EQ(ok.status, 202);
  const std::string id = body_json(ok)["id"];
  for (const std::string& target : std::vector<std::string>{
           "/v1/jobs", "/v1/jobs/" + id, "/v1/jobs/" + id + "/trace", "/v1/sweeps",
           "/openapi.json", "/metrics", "/v1/version", "/v1/schemas/job"}) {
    const HttpResponse none = http(port(), "GET", target);
    EXPECT_EQ(none.status, 401) << target;
    EXPECT_EQ(none.header("www-authenticate"), "Bearer realm=\"smcsim\"") << target;
    EXPECT_EQ(http(port(), "GET", target, "", {{"Authorization", "Bearer s3cre"}}).status, 401)
        << target;
    EXPECT_NE(http(port(), "GET", target, "", auth).status, 401) << target;
  }
  for (const char* probe : {"/healthz", "/livez", "/readyz"}) {
    EXPECT_EQ(http(port(), "GET", probe).status, 200) << probe;
  }
}

TEST_F(JobsApiWithToken, MutatingRequestsNeedTheBearerToken) {
  const HttpResponse none = post_job(port(), kQuickJob);
  EXPECT_EQ(none.status, 401);
  EXPECT_EQ(none.header("www-authenticate"), "Bearer realm=\"smcsim\"");
  EXPECT_EQ(post_job(port(), kQuickJob, {{"Authorization", "Bearer s3cre"}}).status, 401);
  EXPECT_EQ(post_job(port(), kQuickJob, {{"Authorization", "Bearer s3cret!"}}).status, 401);
  const HttpResponse ok = post_job(port(), kQuickJob, {{"Authorization", "Bearer s3cret"}});
  ASSERT_EQ(ok.status, 202);
  const std::string id = body_json(ok)["id"];
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id).status, 200);  // reads stay open
  EXPECT_EQ(http(port(), "DELETE", "/v1/jobs/" + id).status, 401);
}

TEST_F(JobsApi, BoundsWithoutSimulating) {
  const HttpResponse r = http(port(), "POST", "/v1/bounds", R"({"xi": 1})");
  ASSERT_EQ(r.status, 200) << r.body;
  const json b = body_json(r);
  EXPECT_NEAR(b["m_plus"].get<double>(), 14.3007, 1e-4);
  EXPECT_NEAR(b["tau0_min"].get<double>(), 138.5, 0.1);
  EXPECT_EQ(http(port(), "POST", "/v1/bounds", R"({"robot": {"m9": 1}})").status, 400);
  EXPECT_EQ(http(port(), "POST", "/v1/bounds", R"({"robot": {"l2": -1}})").status, 422);
}

TEST_F(JobsApi, VersionNamesTheBuildAndEveryJobTheBuildThatRanIt) {
  const HttpResponse v = http(port(), "GET", "/v1/version");
  ASSERT_EQ(v.status, 200);
  const json version = body_json(v);
  EXPECT_TRUE(
      std::regex_match(version["version"].get<std::string>(), std::regex(R"(\d+\.\d+\.\d+)")))
      << version.dump();
  // A git commit (dirty when built from a tree with uncommitted changes), or unknown outside
  // a repository without SMCSIM_GIT_COMMIT.
  EXPECT_TRUE(std::regex_match(version["commit"].get<std::string>(),
                               std::regex("[0-9a-f]{40}(-dirty)?|unknown")))
      << version.dump();
  const json queued = body_json(post_job(port(), kQuickJob));
  EXPECT_TRUE(queued["software"].is_null()) << queued.dump();  // nothing has run it yet
  const json done = wait_for(port(), queued["id"]);
  ASSERT_EQ(done["status"], "succeeded");
  EXPECT_EQ(done["software"], version);
  const json listed = body_json(http(port(), "GET", "/v1/jobs"))["jobs"][0];
  EXPECT_EQ(listed["software"], version);
  EXPECT_TRUE(body_json(http(port(), "GET", "/openapi.json"))["paths"].contains("/v1/version"));
}

TEST_F(JobsApi, MetricsOpenApiAndSchemasAreServed) {
  const std::string id = submit(port(), kQuickJob);
  wait_for(port(), id);
  const HttpResponse m = http(port(), "GET", "/metrics");
  EXPECT_TRUE(m.header("content-type").starts_with("text/plain; version=0.0.4"));
  for (const char* name :
       {"smcsim_jobs{status=\"succeeded\"} 1", "smcsim_queue_depth 0",
        "smcsim_job_run_seconds_count 1",
        "smcsim_http_requests_total{method=\"POST\",route=\"/v1/jobs\",code=\"202\"} 1"}) {
    EXPECT_NE(m.body.find(name), std::string::npos) << name << "\n" << m.body;
  }
  const json openapi = body_json(http(port(), "GET", "/openapi.json"));
  EXPECT_EQ(openapi["openapi"], "3.1.0");
  EXPECT_TRUE(openapi["paths"].contains("/v1/jobs/{id}/trace"));
  const json schema = body_json(http(port(), "GET", "/v1/schemas/job"));
  EXPECT_EQ(schema["$schema"], "https://json-schema.org/draft/2020-12/schema");
  EXPECT_EQ(body_json(http(port(), "GET", "/v1/schemas/job.schema.json")), schema);
  EXPECT_EQ(http(port(), "GET", "/v1/schemas/nope").status, 404);
}

// The repository's openapi.json refers to the schema files beside it; the served copy must
// refer to routes of the server instead, each of which answers with that schema.
TEST_F(JobsApi, EveryExternalRefOfTheServedDocumentResolvesOnTheServer) {
  const json openapi = body_json(http(port(), "GET", "/openapi.json"));
  std::set<std::string> targets;
  const std::function<void(const json&)> walk = [&](const json& node) {
    if (node.is_object()) {
      for (const auto& [key, value] : node.items()) {
        if (key == "$ref" && value.is_string() && value.get<std::string>().rfind('#', 0) != 0) {
          targets.insert(value.get<std::string>().substr(0, value.get<std::string>().find('#')));
        } else {
          walk(value);
        }
      }
    } else if (node.is_array()) {
      for (const json& item : node) walk(item);
    }
  };
  walk(openapi);
  EXPECT_EQ(targets.size(), 4U);
  for (const std::string& target : targets) {
    ASSERT_EQ(target.rfind("/v1/schemas/", 0), 0U) << target;
    const HttpResponse r = http(port(), "GET", target);
    EXPECT_EQ(r.status, 200) << target;
    EXPECT_EQ(body_json(r)["$schema"], "https://json-schema.org/draft/2020-12/schema") << target;
  }
  // The document's enum of schema names is what the server serves.
  const json names = openapi["paths"]["/v1/schemas/{name}"]["get"]["parameters"][0]["schema"]["enum"];
  EXPECT_EQ(names.size(), 8U);
  for (const json& name : names) {
    EXPECT_EQ(http(port(), "GET", "/v1/schemas/" + name.get<std::string>()).status, 200) << name;
  }
}

}  // namespace
}  // namespace smcsim::testing
