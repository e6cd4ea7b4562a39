// The query strings (and path tails) of the GET routes that take them: traces, plots,
// points, lists, comparisons, a job's and a sweep's ?wait=, over an in-process App with one finished job and one finished
// sweep. Every request must be answered below 500.
// Input: byte 0 picks the route, the rest is "k=v&k=v..." taken raw (no percent-decoding,
// as httplib hands the handlers decoded text that can hold any byte).
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <thread>

#include <nlohmann/json.hpp>

#include "app.hpp"
#include "config.hpp"

namespace {

using namespace smcsim::server;

App* app = nullptr;
std::string job_id;
std::string sweep_id;

Response call(const std::string& method, const std::string& path, const std::string& body = "") {
  Request r;
  r.method = method;
  r.path = path;
  r.body = body;
  r.headers["Content-Type"] = "application/json";
  return app->router().dispatch(r);
}

std::string finished(const std::string& collection, const std::string& body) {
  const Response posted = call("POST", collection, body);
  const std::string id = nlohmann::json::parse(posted.body).at("id");
  for (int i = 0; i < 6000; ++i) {  // at most 60 s: the job and the sweep take milliseconds
    const std::string status =
        nlohmann::json::parse(call("GET", collection + "/" + id).body).at("status");
    if (status == "succeeded") return id;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  const std::string dir =
      std::filesystem::temp_directory_path() / ("smcsim_fuzz_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  Config config;
  config.db = dir + "/fuzz.db";
  app = new App(config);  // lives for the process: libFuzzer exits without unwinding
  const std::string quick = R"({"trajectory": {"period": 0.5}, "simulation": {"duration": 0.5}})";
  job_id = finished("/v1/jobs", quick);
  sweep_id = finished("/v1/sweeps", R"({"mode": "grid", "base": )" + quick +
                                        R"(, "vary": {"/controller/tau0": [20, 50]}})");
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  static const std::string kRoutes[] = {
      "/v1/jobs/" + job_id + "/trace",
      "/v1/jobs/" + job_id + "/plots/",
      "/v1/jobs",
      "/v1/plots/compare.svg",
      "/v1/sweeps/" + sweep_id + "/points",
      "/v1/sweeps/" + sweep_id + "/plots/",
      "/v1/sweeps/" + sweep_id + "/points/",
      "/v1/sweeps/" + sweep_id,
      "/v1/sweeps",
      "/v1/jobs/" + job_id,  // ?wait= (finished: answered at once)
  };
  const std::string input(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::size_t route = data[0] % std::size(kRoutes);
  Request r;
  r.method = "GET";
  r.path = kRoutes[route];
  std::string query = input;
  // Routes ending in '/' take the path tail up to the first '?': a plot kind, a point number.
  if (r.path.back() == '/') {
    const std::size_t q = input.find('?');
    r.path += input.substr(0, q);
    query = q == std::string::npos ? "" : input.substr(q + 1);
  }
  for (std::size_t start = 0; start <= query.size();) {
    const std::size_t amp = std::min(query.find('&', start), query.size());
    const std::string pair = query.substr(start, amp - start);
    const std::size_t eq = pair.find('=');
    if (!pair.empty()) {
      r.query.emplace(pair.substr(0, eq), eq == std::string::npos ? "" : pair.substr(eq + 1));
    }
    start = amp + 1;
  }
  const Response response = app->router().dispatch(r);
  if (response.status >= 500) __builtin_trap();
  return 0;
}
