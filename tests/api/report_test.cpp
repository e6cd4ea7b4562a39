// The HTML report in a real browser: Debian's headless Chromium loads it from the server.
#include <gtest/gtest.h>

#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "api_util.hpp"
#include "png_check.hpp"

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
  const nlohmann::json version = body_json(http(server.port(), "GET", "/v1/version"));
  // What simulated it, with the spec all it takes to run it again.
  const std::string software =
      "smcsim " + version["version"].get<std::string>() + ", commit <code>" +
      (version["commit"].is_string() ? version["commit"].get<std::string>() : "unknown") +
      "</code>";
  for (const std::string& needle :
       {std::string("<!DOCTYPE html>"), std::string("tau0_min"), std::string("rms_ee_error"),
        std::string("id=\"plot-workspace\""), std::string("id=\"plot-phase\""),
        std::string("id=\"plot-dashboard\""), std::string("id=\"plot-animation\""),
        std::string("<animate "), std::string("/trace?format=csv"),
        std::string("&quot;controller&quot;"), std::string("class=\"grid\""), software}) {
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

// Debian's headless Chromium (the Makefile's test packages): skipped only where it is absent.
#define SMCSIM_REQUIRE_CHROMIUM()                                                               \
  do {                                                                                          \
    if (std::system("command -v chromium > /dev/null 2>&1") != 0) {                             \
      GTEST_SKIP() << "chromium is missing (Debian's chromium, installed by `make test`): the " \
                      "report is not checked in a browser";                                     \
    }                                                                                           \
  } while (false)

// A server with one finished run of the paper's scenario (the defaults, 5 s), and Chromium
// pointed at it with a profile of its own.
class Browser {
 public:
  Browser() : server_({"--db", dir_.path() + "/smcsim.db"}) {
    id_ = submit(server_.port(), R"({"name": "report in a browser"})");
    EXPECT_EQ(wait_for(server_.port(), id_)["status"], "succeeded");
  }
  std::string url(const std::string& path) const {
    return "http://127.0.0.1:" + std::to_string(server_.port()) + "/v1/jobs/" + id_ + path;
  }
  std::string file(const std::string& name) const { return dir_.path() + "/" + name; }
  // Runs chromium with `args` (its stderr, the console included, to `log`); true on exit 0.
  bool chromium(const std::string& args, const std::string& log) const {
    const std::string command =
        "timeout 120 chromium --headless --no-sandbox --disable-gpu --no-first-run "
        "--hide-scrollbars --user-data-dir='" +
        dir_.path() + "/profile' --enable-logging=stderr --v=0 " + args + " 2> '" + log + "'";
    return std::system(command.c_str()) == 0;
  }

 private:
  TempDir dir_;
  ServerProcess server_;
  std::string id_;
};

Image read_png(const std::string& path) {
  Image image;
  EXPECT_TRUE(decode_png(slurp(path), image)) << path << " is not a PNG";
  return image;
}

TEST(Report, RendersInChromiumWithEveryPlotAndNoConsoleError) {
  SMCSIM_REQUIRE_CHROMIUM();
  const Browser b;
  const std::string dom = b.file("dom.html"), log = b.file("chromium.log");
  ASSERT_TRUE(b.chromium(
      "--window-size=1300,4000 --dump-dom '" + b.url("/report") + "' > '" + dom + "'", log))
      << slurp(log);
  const std::string page = slurp(dom);
  for (const char* kind : {"dashboard", "animation", "workspace", "joints", "errors", "torques",
                           "sliding", "phase", "spectrum"}) {
    const std::string figure = "id=\"plot-" + std::string(kind) + "\"";
    const auto at = page.find(figure);
    ASSERT_NE(at, std::string::npos) << kind << " missing from the rendered DOM";
    EXPECT_NE(page.find("<svg", at), std::string::npos) << kind;
  }
  const std::string messages = slurp(log);
  EXPECT_EQ(messages.find("CONSOLE"), std::string::npos) << messages;
  EXPECT_EQ(messages.find("Uncaught"), std::string::npos) << messages;

  // A window as wide as a laptop's: the grid puts plots side by side, and the page is drawn.
  const std::string png = b.file("report.png");
  ASSERT_TRUE(
      b.chromium("--window-size=1400,2400 --screenshot='" + png + "' '" + b.url("/report") + "'",
                 b.file("screenshot.log")))
      << slurp(b.file("screenshot.log"));
  const Image image = read_png(png);
  EXPECT_EQ(image.width, 1400u);
  std::set<std::uint32_t> colours;
  std::size_t other = 0;
  for (const std::uint32_t c : image.rgba) {
    if (colours.size() < 64) colours.insert(c);
    other += c != image.rgba.front() ? 1u : 0u;
  }
  EXPECT_GE(colours.size(), 16u) << "plots in colour, not a blank page";
  EXPECT_GT(static_cast<double>(other), 0.02 * static_cast<double>(image.rgba.size()));
}

TEST(Report, PrintsFromChromiumToAFewA4Pages) {
  SMCSIM_REQUIRE_CHROMIUM();
  ASSERT_EQ(std::system("command -v pdfinfo > /dev/null 2>&1"), 0)
      << "pdfinfo is missing: `make test` installs Debian's poppler-utils";
  const Browser b;
  const std::string pdf = b.file("report.pdf"), info = b.file("pdfinfo.txt");
  ASSERT_TRUE(
      b.chromium("--no-pdf-header-footer --print-to-pdf='" + pdf + "' '" + b.url("/report") + "'",
                 b.file("print.log")))
      << slurp(b.file("print.log"));
  ASSERT_EQ(std::system(("pdfinfo '" + pdf + "' > '" + info + "'").c_str()), 0);
  const std::string text = slurp(info);
  const auto at = text.find("Pages:");
  ASSERT_NE(at, std::string::npos) << text;
  const int pages = std::stoi(text.substr(at + 6));
  // The issue's "a few pages": tables, the dashboard, the animation's last frame, seven plots
  // two to a row and the spec; today 4.
  EXPECT_GE(pages, 1) << text;
  EXPECT_LE(pages, 6) << text;
  EXPECT_NE(text.find("A4"), std::string::npos) << text;
}

TEST(Report, TheAnimationsFramesAdvanceInChromium) {
  SMCSIM_REQUIRE_CHROMIUM();
  const Browser b;
  // Virtual time drives SMIL: 0.5 s and 2.5 s into the 5 s run show the arm in other places.
  std::vector<Image> frames;
  for (const int ms : {500, 2500}) {
    const std::string png = b.file("frame" + std::to_string(ms) + ".png");
    ASSERT_TRUE(b.chromium("--window-size=640,640 --virtual-time-budget=" + std::to_string(ms) +
                               " --screenshot='" + png + "' '" + b.url("/plots/animation.svg") +
                               "'",
                           b.file("animation.log")))
        << slurp(b.file("animation.log"));
    frames.push_back(read_png(png));
  }
  ASSERT_EQ(frames[0].rgba.size(), frames[1].rgba.size());
  std::size_t changed = 0;
  for (std::size_t i = 0; i < frames[0].rgba.size(); ++i) {
    changed += frames[0].rgba[i] != frames[1].rgba[i] ? 1u : 0u;
  }
  // The arm (5 px wide, about 300 px long at this scale) moved, and the paths grew.
  EXPECT_GT(changed, 1000u);
  EXPECT_EQ(slurp(b.file("animation.log")).find("CONSOLE"), std::string::npos);
}

}  // namespace
}  // namespace smcsim::testing
