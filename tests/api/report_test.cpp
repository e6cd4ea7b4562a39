// The HTML report in a real browser: Debian's headless Chromium loads it from the server.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(Report, IsSelfContainedHtmlWithTablesPlotsAndLinks) {
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db"});
  const std::string id = submit(server.port(), kQuickJob);
  ASSERT_EQ(wait_for(server.port(), id)["status"], "succeeded");
  const HttpResponse r = http(server.port(), "GET", "/v1/jobs/" + id + "/report");
  ASSERT_EQ(r.status, 200);
  EXPECT_EQ(r.header("content-type"), "text/html; charset=utf-8");
  EXPECT_FALSE(r.header("etag").empty());
  for (const char* needle : {"<!DOCTYPE html>", "tau0_min", "rms_ee_error", "id=\"plot-workspace\"",
                             "id=\"plot-phase\"", "/trace?format=csv", "&quot;controller&quot;"}) {
    EXPECT_NE(r.body.find(needle), std::string::npos) << needle;
  }
  // Self-contained: nothing is fetched from elsewhere.
  EXPECT_EQ(r.body.find("<script"), std::string::npos);
  EXPECT_EQ(r.body.find("src=\"http"), std::string::npos);
  EXPECT_EQ(r.body.find("<link"), std::string::npos);
  const std::string long_id = submit(server.port(), kLongJob);
  wait_for(server.port(), long_id, {"running"});
  EXPECT_EQ(http(server.port(), "GET", "/v1/jobs/" + long_id + "/report").status, 409);
  http(server.port(), "DELETE", "/v1/jobs/" + long_id);
}

TEST(Report, RendersInChromiumWithEveryPlotAndNoConsoleError) {
  ASSERT_EQ(std::system("command -v chromium > /dev/null"), 0)
      << "chromium is missing: `make test` installs Debian's chromium package";
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db"});
  const std::string id = submit(server.port(), R"({"name": "report in a browser"})");
  ASSERT_EQ(wait_for(server.port(), id)["status"], "succeeded");
  const std::string url =
      "http://127.0.0.1:" + std::to_string(server.port()) + "/v1/jobs/" + id + "/report";
  const std::string chromium =
      "timeout 120 chromium --headless --no-sandbox --disable-gpu "
      "--no-first-run --user-data-dir='" +
      dir.path() +
      "/profile' "
      "--enable-logging=stderr --v=0 --window-size=1300,4000 ";
  const std::string dom = dir.path() + "/dom.html", log = dir.path() + "/chromium.log";
  ASSERT_EQ(
      std::system((chromium + "--dump-dom '" + url + "' > '" + dom + "' 2> '" + log + "'").c_str()),
      0)
      << slurp(log);
  const std::string page = slurp(dom);
  for (const char* kind : {"workspace", "joints", "errors", "torques", "sliding", "phase"}) {
    const std::string figure = "id=\"plot-" + std::string(kind) + "\"";
    const auto at = page.find(figure);
    ASSERT_NE(at, std::string::npos) << kind << " missing from the rendered DOM";
    EXPECT_NE(page.find("<svg", at), std::string::npos) << kind;
  }
  const std::string messages = slurp(log);
  EXPECT_EQ(messages.find("CONSOLE"), std::string::npos) << messages;
  EXPECT_EQ(messages.find("Uncaught"), std::string::npos) << messages;

  const std::string png = dir.path() + "/report.png";
  ASSERT_EQ(
      std::system((chromium + "--screenshot='" + png + "' '" + url + "' 2> /dev/null").c_str()), 0);
  ASSERT_TRUE(std::filesystem::exists(png));
  EXPECT_GT(std::filesystem::file_size(png), 100'000u) << "a page of plots, not a blank one";
}

}  // namespace
}  // namespace smcsim::testing
