#include "app.hpp"

#include <filesystem>

#include <nlohmann/json.hpp>

#include "api/problem.hpp"
#include "log.hpp"
#include "store/sqlite.hpp"

namespace smcsim::server {

struct App::State {
  Config config;
  std::unique_ptr<Database> db;
  std::atomic<bool> draining{false};
};

namespace {

Response json_response(int status, const nlohmann::json& body) {
  Response r;
  r.status = status;
  r.body = body.dump();
  return r;
}

}  // namespace

App::App(const Config& config) : state_(std::make_unique<State>()) {
  state_->config = config;
  const std::filesystem::path db_path(config.db);
  if (db_path.has_parent_path()) std::filesystem::create_directories(db_path.parent_path());
  state_->db = std::make_unique<Database>(config.db);
  router_.set_logger(log_line);

  router_.add("GET", "/livez", [](const Request&) {
    return json_response(200, {{"status", "ok"}});
  });
  const auto ready = [this](const Request&) {
    if (state_->draining) {
      return problem_response(503, "", "the server is shutting down")
          .set_header("Retry-After", "1");
    }
    Statement ping(*state_->db, "SELECT 1");
    ping.step();
    return json_response(200, {{"status", "ok"}});
  };
  router_.add("GET", "/readyz", ready);
  router_.add("GET", "/healthz", ready);
}

App::~App() = default;

void App::begin_drain() {
  state_->draining = true;
}

void App::finish_work() {}

}  // namespace smcsim::server
