// Plot endpoints over HTTP: content, caching, errors, comparison.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "api_util.hpp"
#include "png_check.hpp"
#include "svg_axes.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

class PlotsApi : public ::testing::Test {
 protected:
  TempDir dir_;
  ServerProcess server_{{"--db", dir_.path() + "/smcsim.db"}};
  int port() const { return server_.port(); }
};

TEST_F(PlotsApi, EveryKindIsServedAsSvgWithAStrongETagAnd304) {
  const std::string id = submit(port(), kQuickJob);
  ASSERT_EQ(wait_for(port(), id)["status"], "succeeded");
  for (const char* kind :
       {"workspace", "joints", "errors", "torques", "sliding", "phase", "spectrum", "dashboard"}) {
    const std::string target = "/v1/jobs/" + id + "/plots/" + kind + ".svg";
    const HttpResponse r = http(port(), "GET", target);
    ASSERT_EQ(r.status, 200) << kind << ": " << r.body.substr(0, 200);
    EXPECT_EQ(r.header("content-type"), "image/svg+xml");
    EXPECT_TRUE(r.body.starts_with("<?xml")) << kind;
    const std::string etag = r.header("etag");
    ASSERT_FALSE(etag.empty());
    EXPECT_EQ(etag.front(), '"');  // strong: not W/
    EXPECT_EQ(r.header("cache-control"), "public, max-age=31536000, immutable");
    const HttpResponse again = http(port(), "GET", target, "", {{"If-None-Match", etag}});
    EXPECT_EQ(again.status, 304) << kind;
    EXPECT_TRUE(again.body.empty());
    EXPECT_EQ(again.header("etag"), etag);
  }
  // Another size is another representation.
  const std::string base = "/v1/jobs/" + id + "/plots/torques.svg";
  EXPECT_NE(http(port(), "GET", base + "?width=640&height=300").header("etag"),
            http(port(), "GET", base).header("etag"));
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/errors.svg?scale=log").status, 200);
}

TEST_F(PlotsApi, TracesAreCachedToo) {
  const std::string id = submit(port(), kQuickJob);
  wait_for(port(), id);
  const HttpResponse r = http(port(), "GET", "/v1/jobs/" + id + "/trace?channels=t");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/trace?channels=t", "",
                 {{"If-None-Match", "\"other\", " + r.header("etag")}})
                .status,
            304);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/trace?channels=t", "",
                 {{"If-None-Match", "\"other\""}})
                .status,
            200);
}

TEST_F(PlotsApi, LargeResponsesAreGzippedWhenAsked) {
  const std::string id = submit(port(), kQuickJob);
  wait_for(port(), id);
  const HttpResponse r = http(port(), "GET", "/v1/jobs/" + id + "/plots/dashboard.svg", "",
                              {{"Accept-Encoding", "gzip"}});
  EXPECT_EQ(r.status, 200);
  EXPECT_EQ(r.header("content-encoding"), "gzip");
  EXPECT_EQ(static_cast<unsigned char>(r.body[0]), 0x1f);  // gzip magic
}

TEST_F(PlotsApi, UnknownKindBadSizeAndUnfinishedJobAreProblems) {
  const std::string id = submit(port(), kQuickJob);
  wait_for(port(), id);
  const HttpResponse unknown = http(port(), "GET", "/v1/jobs/" + id + "/plots/bode.svg");
  EXPECT_EQ(unknown.status, 404);
  EXPECT_NE(unknown.body.find("workspace"), std::string::npos) << "lists the kinds";
  EXPECT_NE(unknown.body.find("spectrum"), std::string::npos) << "lists the kinds";
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/workspace.png").status, 404);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/workspace.svg?width=5").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/workspace.svg?width=1e9").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/errors.svg?scale=db").status, 400);
  // A kind without a log form takes no scale, and does not list it as accepted.
  const HttpResponse widht = http(port(), "GET", "/v1/jobs/" + id + "/plots/workspace.svg?widht=5");
  EXPECT_EQ(widht.status, 400);
  EXPECT_NE(widht.body.find("accepted: width, height, t0, t1"), std::string::npos) << widht.body;
  const HttpResponse log = http(port(), "GET", "/v1/jobs/" + id + "/plots/errors.svg?widht=5");
  EXPECT_NE(log.body.find("accepted: width, height, scale, t0, t1"), std::string::npos) << log.body;
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + id + "/plots/bode.svg?scale=log").status, 404);

  const std::string long_id = submit(port(), kLongJob);
  wait_for(port(), long_id, {"running"});
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + long_id + "/plots/workspace.svg").status, 409);
  // A bad query is 400 before the run has finished, not 409.
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + long_id + "/plots/workspace.svg?scale=log").status,
            400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + long_id + "/plots/errors.svg?width=5").status, 400);
  http(port(), "DELETE", "/v1/jobs/" + long_id);
}

TEST_F(PlotsApi, TheAnimationIsLinkedCachedAndTakesAValidatedSpeed) {
  const std::string id = submit(port(), kQuickJob);
  const json job = wait_for(port(), id);
  ASSERT_EQ(job["status"], "succeeded");
  const std::string target = "/v1/jobs/" + id + "/plots/animation.svg";
  EXPECT_EQ(job["links"]["plots"].value("animation", ""), target);
  const HttpResponse r = http(port(), "GET", target);
  ASSERT_EQ(r.status, 200) << r.body.substr(0, 300);
  EXPECT_EQ(r.header("content-type"), "image/svg+xml");
  EXPECT_EQ(r.header("x-trace-complete"), "true");
  // Real time: the 0.5 s run plays in 0.5 s.
  EXPECT_NE(r.body.find("dur=\"0.500s\""), std::string::npos);
  EXPECT_EQ(http(port(), "GET", target, "", {{"If-None-Match", r.header("etag")}}).status, 304);
  const HttpResponse slow = http(port(), "GET", target + "?speed=0.25&width=300&height=300");
  ASSERT_EQ(slow.status, 200);
  EXPECT_NE(slow.body.find("dur=\"2.000s\""), std::string::npos);
  EXPECT_NE(slow.header("etag"), r.header("etag"));
  for (const char* bad : {"0", "-1", "100.5", "fast", "nan", "inf", ""}) {
    const HttpResponse e = http(port(), "GET", target + "?speed=" + bad);
    EXPECT_EQ(e.status, 400) << bad;
    EXPECT_NE(e.body.find(R"("path":"/speed")"), std::string::npos) << bad << ": " << e.body;
  }
  // The plots' own parameters are not the animation's: refused, not ignored.
  const HttpResponse scale = http(port(), "GET", target + "?scale=log");
  EXPECT_EQ(scale.status, 400);
  EXPECT_NE(scale.body.find(R"("path":"/scale")"), std::string::npos) << scale.body;
  // A sweep point has one too.
  const std::string sweep = submit_sweep(port(), R"({"mode": "grid",
      "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}},
      "vary": {"/controller/tau0": [50]}})");
  ASSERT_EQ(wait_for_sweep(port(), sweep)["status"], "succeeded");
  const HttpResponse point =
      http(port(), "GET", "/v1/sweeps/" + sweep + "/points/0/plots/animation.svg");
  ASSERT_EQ(point.status, 200) << point.body.substr(0, 300);
  EXPECT_NE(point.body.find("<animate"), std::string::npos);
}

TEST_F(PlotsApi, ADivergedJobShowsItsSamplesUpToTheDivergenceMarkedIncomplete) {
  const std::string id = submit(port(), kDivergingJob);
  const json job = wait_for(port(), id);
  ASSERT_EQ(job["status"], "failed") << job.dump();
  const std::int64_t samples = job["samples"].get<std::int64_t>();
  ASSERT_GT(samples, 1);
  ASSERT_LT(samples, 501);  // 5 s at 10 ms in full
  EXPECT_EQ(job["complete"], false);
  const json trace = body_json(http(port(), "GET", "/v1/jobs/" + id + "/trace"));
  const json& t = trace["channels"]["t"];
  const double stopped = t.back().get<double>();
  // How far it got, not 0: the last sample's time over the duration (t_k = k Ts, so within
  // rounding of the decimal).
  EXPECT_NEAR(job["progress"].get<double>(), stopped / 5.0, 1e-12);
  EXPECT_GT(job["progress"].get<double>(), 0.0);
  // Its metrics, over the samples it has: every one a number, and the largest torque and the
  // last tip error are those of the trace.
  ASSERT_TRUE(job["metrics"].is_object()) << job.dump();
  double max_tau = 0.0;
  for (const char* c : {"tau1", "tau2"}) {
    for (const json& v : trace["channels"][c])
      max_tau = std::max(max_tau, std::abs(v.get<double>()));
  }
  EXPECT_EQ(job["metrics"]["max_abs_tau"].get<double>(), max_tau);
  const auto last = [&](const char* c) { return trace["channels"][c].back().get<double>(); };
  EXPECT_DOUBLE_EQ(job["metrics"]["final_ee_error"].get<double>(),
                   std::hypot(last("xd") - last("x"), last("yd") - last("y")));
  EXPECT_TRUE(job["bounds"].is_object());
  // Every plot, the report and a comparison answer from those samples, marked incomplete.
  for (const auto& [kind, href] : job["links"]["plots"].items()) {
    const HttpResponse r = http(port(), "GET", href.get<std::string>());
    ASSERT_EQ(r.status, 200) << kind << ": " << r.body.substr(0, 300);
    EXPECT_EQ(r.header("x-trace-complete"), "false") << kind;
    EXPECT_NE(r.body.find("(incomplete: failed at t = "), std::string::npos) << kind;
  }
  const HttpResponse report = http(port(), "GET", "/v1/jobs/" + id + "/report");
  ASSERT_EQ(report.status, 200) << report.body.substr(0, 300);
  EXPECT_EQ(report.header("x-trace-complete"), "false");
  const std::string quick = submit(port(), kQuickJob);
  ASSERT_EQ(wait_for(port(), quick)["status"], "succeeded");
  EXPECT_EQ(
      http(port(), "GET", "/v1/jobs/" + quick + "/plots/joints.svg").header("x-trace-complete"),
      "true");
  const HttpResponse both =
      http(port(), "GET", "/v1/plots/compare.svg?kind=errors&jobs=" + quick + "," + id);
  ASSERT_EQ(both.status, 200) << both.body.substr(0, 300);
  EXPECT_EQ(both.header("x-trace-complete"), "false");
}

TEST_F(PlotsApi, CompareOverlaysUpToEightJobs) {
  std::vector<std::string> ids;
  for (int i = 0; i < 8; ++i) {
    ids.push_back(submit(
        port(), R"({"name": "phi )" + std::to_string(i) +
                    R"(", "controller": {"boundary_layer": )" + std::to_string(0.05 * i) +
                    R"(}, "trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}})"));
  }
  std::string all;
  for (const std::string& id : ids) {
    wait_for(port(), id);
    all += (all.empty() ? "" : ",") + id;
  }
  for (const char* kind : {"workspace", "torques", "errors", "sliding"}) {
    const HttpResponse r =
        http(port(), "GET", "/v1/plots/compare.svg?kind=" + std::string(kind) + "&jobs=" + all);
    ASSERT_EQ(r.status, 200) << kind << r.body.substr(0, 200);
    for (int i = 0; i < 8; ++i) {
      EXPECT_NE(r.body.find("phi " + std::to_string(i)), std::string::npos) << kind << " legend";
    }
  }
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=" + ids[0]).status, 200);
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=" + all + "," + ids[0]).status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=").status, 400);
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=nope").status, 404);
  EXPECT_EQ(http(port(), "GET", "/v1/plots/compare.svg?jobs=" + ids[0] + "&kind=phase").status,
            400);
}

const char* const kKinds[] = {"workspace", "joints", "errors",   "torques",
                              "sliding",   "phase",  "spectrum", "dashboard"};

// The document size of a plot answer (its viewBox), from the <svg> element.
std::pair<double, double> svg_size(const std::string& svg) {
  const std::size_t at = svg.find("<svg");
  const std::string tag = svg.substr(at, svg.find('>', at) - at);
  return {attr(tag, "width"), attr(tag, "height")};
}

// The paper job, and the same with its torques saturated at [30, 10] N·m, as served: every axis
// of every plot readable at the default size and at the smallest (200 x 200; the dashboard
// 900 x 600; plots_test covers more sizes). The code before drew errors.svg's joint-error axis
// with one label "0.000" and the limited job's joint-1 torque axis with one label "0".
TEST_F(PlotsApi, EveryAxisOfEveryPlotIsReadableAtEverySize) {
  const std::string paper = submit(port(), R"({"name": "paper"})");
  const std::string limited = submit(port(), R"({"name": "limited", "torque_limit": [30, 10]})");
  ASSERT_EQ(wait_for(port(), paper)["status"], "succeeded");
  ASSERT_EQ(wait_for(port(), limited)["status"], "succeeded");
  for (const std::string& id : {paper, limited}) {
    for (const char* kind : kKinds) {
      const bool dashboard = std::string(kind) == "dashboard";
      for (const char* size : {"", "?width=200&height=200"}) {
        std::string query = size;
        if (dashboard && query == "?width=200&height=200") query = "?width=900&height=600";
        const HttpResponse r =
            http(port(), "GET", "/v1/jobs/" + id + "/plots/" + kind + ".svg" + query);
        ASSERT_EQ(r.status, 200) << kind << query << r.body.substr(0, 300);
        const auto [w, h] = svg_size(r.body);
        expect_readable_axes(r.body, w, h, id.substr(0, 6) + " " + kind + query);
        if (query.empty() || dashboard) expect_clear_annotations(r.body, std::string(kind) + query);
      }
    }
  }
  // The two cases of the issue, by name.
  const std::vector<ParsedChart> errors =
      parse_charts(http(port(), "GET", "/v1/jobs/" + paper + "/plots/errors.svg").body);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_GE(errors[0].y_ticks.size(), 4u) << "joint error axis";
  const std::string torques =
      http(port(), "GET", "/v1/jobs/" + limited + "/plots/torques.svg").body;
  const std::vector<ParsedChart> limits = parse_charts(torques);
  ASSERT_EQ(limits.size(), 2u);
  EXPECT_GE(limits[0].y_ticks.size(), 4u) << "torque axis of joint 1";
  // The ±limit lines carry their numbers.
  for (const char* label :
       {"+limit = 30 N·m", "-limit = -30 N·m", "+limit = 10 N·m", "-limit = -10 N·m"}) {
    EXPECT_NE(torques.find(label), std::string::npos) << label;
  }
  // The dashboard's six panels need 300 x 272 px each.
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + paper + "/plots/dashboard.svg?width=899").status,
            400);
  EXPECT_EQ(http(port(), "GET", "/v1/jobs/" + paper + "/plots/dashboard.svg?height=599").status,
            400);
}

// Every plot of the paper job, a comparison and a sweep's plots, drawn by rsvg-convert: a PNG
// of the plot's size that is not blank.
TEST_F(PlotsApi, EveryPlotRendersNonBlankInARealRenderer) {
  SMCSIM_REQUIRE_RSVG();
  const std::string paper = submit(port(), R"({"name": "paper"})");
  const std::string sweep = submit_sweep(port(), R"({"name": "tau0", "mode": "grid",
      "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}},
      "vary": {"/controller/tau0": [20, 50, 100]}})");
  const std::string types = submit_sweep(port(), R"({"name": "laws", "mode": "grid",
      "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}},
      "vary": {"/controller": [{"type": "unit_vector"}, {"type": "super_twisting"},
                               {"type": "computed_torque"}]}})");
  const std::string grid2 = submit_sweep(port(), R"({"name": "tau0 x phi", "mode": "grid",
      "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}},
      "vary": {"/controller/tau0": [20, 50], "/controller/boundary_layer": [0, 0.1]}})");
  ASSERT_EQ(wait_for(port(), paper)["status"], "succeeded");
  for (const char* kind : kKinds) {
    const HttpResponse r = http(port(), "GET", "/v1/jobs/" + paper + "/plots/" + kind + ".svg");
    ASSERT_EQ(r.status, 200);
    const auto [w, h] = svg_size(r.body);
    expect_renders_non_blank(r.body, w, h, kind);
  }
  const HttpResponse compare =
      http(port(), "GET", "/v1/plots/compare.svg?kind=torques&jobs=" + paper);
  expect_renders_non_blank(compare.body, 800, 500, "compare");
  for (const std::string& id : {sweep, types, grid2}) {
    ASSERT_EQ(wait_for_sweep(port(), id)["status"], "succeeded");
    const HttpResponse r = http(port(), "GET", "/v1/sweeps/" + id + "/plots/rms_ee_error.svg");
    ASSERT_EQ(r.status, 200) << r.body.substr(0, 300);
    expect_renders_non_blank(r.body, 800, 500, "sweep " + id.substr(0, 6));
    expect_readable_axes(r.body, 800, 500, "sweep " + id.substr(0, 6));
  }
}

// A grid over /controller (three control laws) is a categorical axis with a dot per law, and
// sweep axes are labelled by name and unit, not by JSON Pointer.
TEST_F(PlotsApi, SweepPlotsHaveCategoricalAxesAndUnits) {
  const std::string types = submit_sweep(port(), R"({"name": "laws", "mode": "grid",
      "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}},
      "vary": {"/controller": [{"type": "unit_vector"}, {"type": "super_twisting"},
                               {"type": "computed_torque"}]}})");
  const std::string tau0 = submit_sweep(port(), R"({"name": "tau0", "mode": "grid",
      "base": {"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}},
      "vary": {"/controller/tau0": [20, 50, 100], "/controller/c/0": [5, 10]}})");
  ASSERT_EQ(wait_for_sweep(port(), types)["status"], "succeeded");
  const std::string svg =
      http(port(), "GET", "/v1/sweeps/" + types + "/plots/rms_ee_error.svg").body;
  const std::vector<ParsedChart> charts = parse_charts(svg);
  ASSERT_EQ(charts.size(), 1u);
  EXPECT_TRUE(charts[0].categorical_x);
  ASSERT_EQ(charts[0].x_ticks.size(), 3u);
  EXPECT_EQ(charts[0].x_ticks[0].text, "unit_vector");
  EXPECT_EQ(charts[0].x_ticks[1].text, "super_twisting");
  EXPECT_EQ(charts[0].x_ticks[2].text, "computed_torque");
  EXPECT_EQ(smcsim::testing::occurrences(svg, "<circle"), 3u);
  EXPECT_NE(svg.find(">rms_ee_error (m)<"), std::string::npos);
  EXPECT_NE(svg.find(">controller<"), std::string::npos);
  ASSERT_EQ(wait_for_sweep(port(), tau0)["status"], "succeeded");
  const std::string heat =
      http(port(), "GET", "/v1/sweeps/" + tau0 + "/plots/rms_ee_error.svg").body;
  EXPECT_NE(heat.find(">tau0 (N·m)<"), std::string::npos);
  EXPECT_NE(heat.find(">c, joint 1 (1/s)<"), std::string::npos);
  EXPECT_EQ(heat.find(">/controller/tau0<"), std::string::npos);
  expect_readable_axes(heat, 800, 500, "heatmap");
}

TEST_F(PlotsApi, CompareTorquesShowsBothJointsOrTheOneAskedFor) {
  const std::string a = submit(port(), kQuickJob);
  const std::string b =
      submit(port(), R"({"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5},
      "controller": {"boundary_layer": 0.1}})");
  wait_for(port(), a);
  wait_for(port(), b);
  const std::string base = "/v1/plots/compare.svg?kind=torques&jobs=" + a + "," + b;
  const std::string both = http(port(), "GET", base).body;
  EXPECT_EQ(parse_charts(both).size(), 2u);
  EXPECT_NE(both.find("Torque, joint 1"), std::string::npos);
  EXPECT_NE(both.find("Torque, joint 2"), std::string::npos);
  const std::string second = http(port(), "GET", base + "&joint=2").body;
  EXPECT_EQ(parse_charts(second).size(), 1u);
  EXPECT_EQ(second.find("Torque, joint 1"), std::string::npos);
  EXPECT_NE(second.find("tau2 (N·m)"), std::string::npos);
  for (const char* bad : {"&joint=3", "&joint=0", "&joint=", "&joint=one"}) {
    const HttpResponse r = http(port(), "GET", base + bad);
    EXPECT_EQ(r.status, 400) << bad;
    EXPECT_EQ(r.header("content-type"), "application/problem+json") << bad;
    EXPECT_NE(r.body.find("\"/joint\""), std::string::npos) << bad << r.body;
  }
  const HttpResponse other =
      http(port(), "GET", "/v1/plots/compare.svg?kind=errors&joint=1&jobs=" + a);
  EXPECT_EQ(other.status, 400);
  EXPECT_NE(other.body.find("\"/joint\""), std::string::npos);
}

// ?t0=&t1= zooms every plot onto a window (a few periods of the switching), validated as the
// trace's window is.
TEST_F(PlotsApi, AWindowZoomsEveryPlotAndIsValidated) {
  const std::string id = submit(port(), kQuickJob);
  ASSERT_EQ(wait_for(port(), id)["status"], "succeeded");
  for (const char* kind : kKinds) {
    const HttpResponse r =
        http(port(), "GET", "/v1/jobs/" + id + "/plots/" + kind + ".svg?t0=0.1&t1=0.11");
    ASSERT_EQ(r.status, 200) << kind << r.body.substr(0, 300);
    const auto [w, h] = svg_size(r.body);
    expect_readable_axes(r.body, w, h, std::string(kind) + " window");
    if (std::string(kind) == "torques") {
      // The time axis spans the window: ticks between 0.1 and 0.11 s.
      const std::vector<ParsedChart> charts = parse_charts(r.body);
      ASSERT_FALSE(charts.empty());
      for (const SvgText& t : charts[0].x_ticks) {
        double v = 0.0;
        ASSERT_TRUE(label_value(t.text, v)) << t.text;
        EXPECT_GE(v, 0.1 - 1e-12);
        EXPECT_LE(v, 0.11 + 1e-12);
      }
    }
  }
  const HttpResponse compare =
      http(port(), "GET", "/v1/plots/compare.svg?kind=sliding&t0=0.2&t1=0.3&jobs=" + id);
  EXPECT_EQ(compare.status, 200);
  const std::string plot = "/v1/jobs/" + id + "/plots/torques.svg";
  for (const auto& [query, pointer] :
       {std::pair{"?t0=abc", "/t0"}, std::pair{"?t1=inf", "/t1"}, std::pair{"?t0=nan", "/t0"},
        std::pair{"?t0=0.3&t1=0.2", "/t0"}, std::pair{"?t1=", "/t1"}}) {
    for (const std::string& target :
         {plot + query, "/v1/plots/compare.svg" + std::string(query) + "&jobs=" + id}) {
      const HttpResponse r = http(port(), "GET", target);
      EXPECT_EQ(r.status, 400) << target;
      EXPECT_NE(r.body.find(std::string("\"") + pointer + "\""), std::string::npos)
          << target << r.body;
    }
  }
}

}  // namespace
}  // namespace smcsim::testing

namespace smcsim::testing {
namespace {

TEST(PlotsApiLabels, UnnamedJobsAreLabelledByControllerAndGains) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db"});
  const std::string a =
      submit(server.port(), R"({"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5},
      "controller": {"tau0": 40, "boundary_layer": 0.05}})");
  const std::string b =
      submit(server.port(), R"({"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5},
      "controller": {"type": "super_twisting"}})");
  wait_for(server.port(), a);
  wait_for(server.port(), b);
  const HttpResponse r =
      http(server.port(), "GET", "/v1/plots/compare.svg?kind=torques&jobs=" + a + "," + b);
  ASSERT_EQ(r.status, 200);
  EXPECT_NE(r.body.find("unit_vector phi=0.05 tau0=40"), std::string::npos);
  EXPECT_NE(r.body.find("super_twisting k1=30,10 k2=200,50"), std::string::npos);
}

}  // namespace
}  // namespace smcsim::testing
