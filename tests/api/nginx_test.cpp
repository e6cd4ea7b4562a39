// docker/nginx.conf in front of the real server, with Debian's nginx started on loopback: the
// attacks cpp-httplib 0.11 cannot stop itself (long request lines and headers, chunked and
// oversized bodies, slow clients) end at nginx; smcsim stays up, its memory does not grow,
// other clients are served.
#include <gtest/gtest.h>

#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <thread>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

constexpr const char* kNginx = "/usr/sbin/nginx";

int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr);
  socklen_t len = sizeof addr;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  ::close(fd);
  return ntohs(addr.sin_port);
}

// Replaces `from` (which must occur exactly once) by `to`: a drift of docker/nginx.conf away
// from what this test rewrites fails here instead of testing another configuration.
void replace_once(std::string& text, const std::string& from, const std::string& to) {
  const std::size_t at = text.find(from);
  ASSERT_NE(at, std::string::npos) << "docker/nginx.conf no longer has: " << from;
  ASSERT_EQ(text.find(from, at + 1), std::string::npos) << "twice in docker/nginx.conf: " << from;
  text.replace(at, from.size(), to);
}

class Nginx : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_TRUE(std::filesystem::exists(kNginx)) << "Debian's nginx-light is a test dependency";
    std::ifstream in(SMCSIM_NGINX_CONF);
    ASSERT_TRUE(in) << SMCSIM_NGINX_CONF;
    std::stringstream buffer;
    buffer << in.rdbuf();
    std::string conf = buffer.str();
    const std::string d = dir_.path();
    for (const char* temp : {"body", "proxy", "fastcgi", "uwsgi", "scgi"}) {
      std::filesystem::create_directories(d + "/" + temp);
      std::filesystem::permissions(d + "/" + temp, std::filesystem::perms::all);
    }
    port_ = free_port();
    replace_once(conf, "pid /run/nginx.pid;", "pid " + d + "/nginx.pid;");
    replace_once(conf, "error_log /dev/stderr warn;", "error_log " + d + "/error.log warn;");
    replace_once(conf, "access_log /dev/stdout;",
                 "access_log off;\n  client_body_temp_path " + d + "/body;\n  proxy_temp_path " +
                     d + "/proxy;\n  fastcgi_temp_path " + d + "/fastcgi;\n  uwsgi_temp_path " + d +
                     "/uwsgi;\n  scgi_temp_path " + d + "/scgi;");
    replace_once(conf, "listen 8080;", "listen 127.0.0.1:" + std::to_string(port_) + ";");
    replace_once(conf, "server smcsim:8080;",
                 "server 127.0.0.1:" + std::to_string(server_.port()) + ";");
    if (::testing::Test::HasFatalFailure()) return;
    std::ofstream(d + "/nginx.conf") << conf;
    nginx_ = ::fork();
    ASSERT_GE(nginx_, 0);
    if (nginx_ == 0) {
      ::execl(kNginx, kNginx, "-p", d.c_str(), "-c", (d + "/nginx.conf").c_str(), "-g",
              "daemon off;", static_cast<char*>(nullptr));
      ::_exit(127);
    }
    const auto up = [&] {
      try {
        return http(port_, "GET", "/healthz").status == 200;
      } catch (const std::exception&) {
        return false;  // not listening yet
      }
    };
    ASSERT_TRUE(wait_until(up, std::chrono::seconds(30)))
        << "nginx did not come up: " << error_log();
  }
  void TearDown() override {
    if (nginx_ > 0) {
      ::kill(nginx_, SIGTERM);
      ::waitpid(nginx_, nullptr, 0);
    }
  }
  std::string error_log() const {
    std::ifstream in(dir_.path() + "/error.log");
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }
  // The status code of a raw exchange through nginx ("HTTP/1.1 414 ..." -> 414), 0 if none.
  int raw_status(const std::string& bytes) {
    const std::string answer = http_raw(port_, bytes, std::chrono::seconds(20));
    if (!answer.starts_with("HTTP/1.1 ")) return 0;
    return std::stoi(answer.substr(9, 3));
  }

  TempDir dir_;
  ServerProcess server_{{"--db", dir_.path() + "/smcsim.db"}};
  int port_ = 0;
  pid_t nginx_ = -1;
};

TEST_F(Nginx, ProxiesJobsTracesAndSweeps) {
  const std::string id = submit(port_, kQuickJob);
  EXPECT_EQ(wait_for(port_, id)["status"], "succeeded");
  const HttpResponse csv = http(port_, "GET", "/v1/jobs/" + id + "/trace?format=csv&channels=t");
  EXPECT_EQ(csv.status, 200);
  EXPECT_EQ(csv.header("content-type"), "text/csv; charset=utf-8");
  EXPECT_EQ(http(port_, "GET", "/v1/jobs/" + id + "/plots/dashboard.svg").status, 200);
  const HttpResponse sweep = http(port_, "POST", "/v1/sweeps",
                                  R"({"mode": "grid", "base": {"trajectory": {"period": 0.5},
      "simulation": {"duration": 0.5}}, "vary": {"/controller/tau0": [20, 50]}})");
  EXPECT_EQ(sweep.status, 202) << sweep.body;
  // Problems pass through untouched.
  const HttpResponse bad = post_job(port_, R"({"tau_0": 1})");
  EXPECT_EQ(bad.status, 400);
  EXPECT_EQ(bad.header("content-type"), "application/problem+json");
}

// Issue 14's "one reached through make api-test URL=...": the contract test, run the way the
// README tells a user, against the server behind docker/nginx.conf.
TEST_F(Nginx, MakeApiTestPassesThroughTheProxy) {
  const std::string out = dir_.path() + "/api-test.txt";
  const std::string command = "make --no-print-directory -C '" SMCSIM_SOURCE_DIR
                              "' api-test URL=http://127.0.0.1:" +
                              std::to_string(port_) + " PROXY=1 > '" + out + "' 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream in(out);
  std::stringstream text;
  text << in.rdbuf();
  ASSERT_TRUE(WIFEXITED(status)) << text.str();
  EXPECT_EQ(WEXITSTATUS(status), 0) << text.str();
  EXPECT_NE(text.str().find("--proxy"), std::string::npos) << text.str();
  const std::size_t summary = text.str().find("contract: ");
  ASSERT_NE(summary, std::string::npos) << text.str();
  std::cout << "[ contract ] " << text.str().substr(summary) << std::flush;
  EXPECT_EQ(http(port_, "GET", "/v1/jobs?limit=5").status, 200);
}

TEST_F(Nginx, OversizedLinesHeadersAndBodiesStopAtTheProxy) {
  const long rss_before = rss_kib(server_.pid());
  const std::string head =
      "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nConnection: close\r\n"
      "Content-Type: application/json\r\n";
  // CVE-2025-53628: httplib reads request lines and headers of any length.
  EXPECT_EQ(raw_status("GET /" + std::string(20000, 'a') + " HTTP/1.1\r\nHost: x\r\n\r\n"), 414);
  EXPECT_EQ(
      raw_status("GET / HTTP/1.1\r\nHost: x\r\nX-Long: " + std::string(60000, 'b') + "\r\n\r\n"),
      400);
  std::string many = "GET /healthz HTTP/1.1\r\nHost: x\r\n";
  for (int i = 0; i < 2000; ++i)
    many += "X-H" + std::to_string(i) + ": " + std::string(30, 'c') + "\r\n";
  EXPECT_EQ(raw_status(many + "\r\n"), 400);
  // Bodies: a huge Content-Length is refused before anything is read.
  EXPECT_EQ(raw_status(head + "Content-Length: 99999999999999999999999\r\n\r\n{}"), 400);
  EXPECT_EQ(raw_status(head + "Content-Length: 5000000\r\n\r\n{}"), 413);
  // CVE-2025-46728 / CVE-2026-45352: chunked bodies. nginx buffers them and forwards one
  // request with a Content-Length (the bare server answers 411); a negative size is 400;
  // more than 1 MiB in total is 413.
  const std::string job =
      R"({"name": "chunked", "trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}})";
  char size[16];
  std::snprintf(size, sizeof size, "%zx", job.size());
  EXPECT_EQ(raw_status(head + "Transfer-Encoding: chunked\r\n\r\n" + size + "\r\n" + job +
                       "\r\n0\r\n\r\n"),
            202);
  EXPECT_EQ(raw_status(head + "Transfer-Encoding: chunked\r\n\r\n-5\r\nxx\r\n0\r\n\r\n"), 400);
  std::string big = head + "Transfer-Encoding: chunked\r\n\r\n";
  for (int i = 0; i < 40; ++i) big += "10000\r\n" + std::string(0x10000, ' ') + "\r\n";
  EXPECT_EQ(raw_status(big + "0\r\n\r\n"), 413);
  // CVE-2026-22776: compressed request bodies are passed on and refused by smcsim itself.
  EXPECT_EQ(raw_status(head + "Content-Encoding: gzip\r\nContent-Length: 2\r\n\r\n{}"), 415);

  EXPECT_EQ(http(server_.port(), "GET", "/healthz").status, 200);
  EXPECT_EQ(http(port_, "GET", "/healthz").status, 200);
  // Nothing of the attacks reached smcsim's memory: its RSS grew by less than 32 MiB (the
  // one small job ran meanwhile; ASan's own allocator accounts for most of that margin).
  EXPECT_LT(rss_kib(server_.pid()) - rss_before, 32 * 1024);
}

TEST_F(Nginx, SlowClientsHoldNginxNotTheServersThreads) {
  // 48 connections that start a request and stall: more than httplib's 8 pool threads, which
  // on the bare server would each be held until its read timeout.
  std::vector<int> stalled;
  for (int i = 0; i < 48; ++i) {
    const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in addr{};
    addr.sin_family = AF_INET;
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    addr.sin_port = htons(static_cast<std::uint16_t>(port_));
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    const std::string partial = "POST /v1/jobs HTTP/1.1\r\nHost: x\r\nContent-Length: 100\r\n";
    ASSERT_EQ(::send(fd, partial.data(), partial.size(), MSG_NOSIGNAL),
              static_cast<ssize_t>(partial.size()));
    stalled.push_back(fd);
  }
  // Everyone else is served at once, through nginx, while they stall.
  for (int i = 0; i < 20; ++i) {
    EXPECT_EQ(http(port_, "GET", "/healthz").status, 200) << i;
  }
  const std::string id = submit(port_, kQuickJob);
  EXPECT_EQ(wait_for(port_, id)["status"], "succeeded");
  for (const int fd : stalled) ::close(fd);
}

}  // namespace
}  // namespace smcsim::testing
