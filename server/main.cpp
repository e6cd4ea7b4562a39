// smcsim: flags and environment -> Config, wiring, signal handling.
#include <malloc.h>
#include <pthread.h>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>
#include <thread>
#include <vector>

#include "app.hpp"
#include "build_info.hpp"
#include "config.hpp"
#include "http/http_server.hpp"
#include "log.hpp"
#include "store/backup.hpp"
#include "store/store.hpp"

namespace {

std::optional<std::string> env_lookup(const std::string& name) {
  const char* value = std::getenv(name.c_str());
  if (!value) return std::nullopt;
  return std::string(value);
}

// `smcsim backup ...`: 0 copied, 1 failed, 2 usage error.
int run_backup(const std::vector<std::string>& args) {
  using namespace smcsim::server;
  BackupConfig config;
  try {
    config = parse_backup_config(args, env_lookup);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "smcsim: %s\n", e.what());
    return 2;
  }
  if (config.show_help) {
    std::fputs(backup_help_text().c_str(), stdout);
    return 0;
  }
  try {
    BackupOptions options;
    options.force = config.force;
    const BackupReport r = backup_database(config.db, config.dest, options);
    char seconds[32];
    std::snprintf(seconds, sizeof seconds, "%.3f", r.seconds);
    // Restarts say the source was being written to while it was copied.
    const std::string restarts =
        r.restarts > 0 ? ", " + std::to_string(r.restarts) + " restarts" : "";
    std::printf("smcsim backup: %s -> %s: %s pages, %s bytes, %s s%s, integrity_check ok\n",
                config.db.c_str(), config.dest.c_str(), std::to_string(r.pages).c_str(),
                std::to_string(r.bytes).c_str(), seconds, restarts.c_str());
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "smcsim backup: %s\n", e.what());
    return 1;
  }
}

}  // namespace

int main(int argc, char** argv) {
  using namespace smcsim::server;
  if (argc >= 2 && std::string(argv[1]) == "backup") {
    return run_backup(std::vector<std::string>(argv + 2, argv + argc));
  }
  Config config;
  try {
    config = parse_config(std::vector<std::string>(argv + 1, argv + argc), env_lookup);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "smcsim: %s\n", e.what());
    return 2;
  }
  if (config.show_help) {
    std::fputs(help_text().c_str(), stdout);
    return 0;
  }
  if (config.show_version) {
    std::printf("smcsim %s (commit %s)\n", std::string(software_version()).c_str(),
                std::string(software_commit()).c_str());
    return 0;
  }
  if (config.healthcheck_url) return run_healthcheck(*config.healthcheck_url);

  // Every job allocates its trace (680 kB for the paper scenario) and frees it once stored. By
  // default glibc hands the freed top of the heap back to the kernel each time, and the next
  // job page-faults it in again: 2.0 of the 5.1 ms BM_PaperScenario takes on this machine
  // (3.1 ms with MALLOC_TRIM_THRESHOLD_ set like this). Keep up to 128 MiB for reuse.
  mallopt(M_TRIM_THRESHOLD, 128 * 1024 * 1024);
  // Response bodies of a few MB (a JSON trace is 1.6 MB) would otherwise each get a fresh
  // mmap, page-faulted in and unmapped per request: GET trace 114 -> see docs/performance.md.
  mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);

  // Block the stop signals in every thread; one thread waits for them with sigwait, so no
  // work happens in a signal handler.
  sigset_t stop_signals;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGTERM);
  sigaddset(&stop_signals, SIGINT);
  pthread_sigmask(SIG_BLOCK, &stop_signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);

  try {
    App app(config);
    HttpServer http(config, app.router());
    const int port = http.bind();
    std::printf("smcsim listening on http://%s:%d (db %s, %d workers)\n", config.host.c_str(), port,
                redact_db_url(config.db).c_str(), config.workers);
    std::fflush(stdout);

    std::thread signal_thread([&] {
      int signal = 0;
      sigwait(&stop_signals, &signal);
      log_line(std::string("received ") + (signal == SIGTERM ? "SIGTERM" : "SIGINT") +
               ": draining");
      app.begin_drain();
      app.finish_work();
      http.stop();
    });
    const bool ok = http.listen();
    if (!ok) {
      // The listener failed on its own: wake the signal thread so it can finish the work.
      pthread_kill(signal_thread.native_handle(), SIGTERM);
    }
    signal_thread.join();
    log_line("stopped");
    return ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "smcsim: %s\n", e.what());
    return 1;
  }
}
