#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace smcsim::server {

/// Runtime configuration: command-line flags, each with an environment fallback.
struct Config {
  std::string host = "127.0.0.1";
  int port = 8080;  ///< 0 picks a free port (printed on start)
  std::string db = "./data/smcsim.db";
  int workers = 2;                             ///< simulation threads
  std::size_t queue_limit = 1000;              ///< queued jobs before POST answers 503
  std::size_t max_active_sweeps = 8;           ///< sweeps queued or running before 503
  std::int64_t max_queued_simulations = 1'000'000;  ///< across active sweeps, before 503
  std::size_t max_body = 1024 * 1024;          ///< bytes
  /// Requests blocked in GET ...?wait= at once, and open GET .../events streams, before 503.
  /// Each holds an HTTP thread: the pool has this many threads more than the ones that serve
  /// the other requests (http/http_server.cpp).
  std::size_t max_waiters = 64;
  std::size_t max_event_streams = 64;
  std::string token;                           ///< empty: no authentication
  /// Reads need the token too, all but the health probes (/healthz, /livez, /readyz).
  bool token_reads = false;
  std::uint64_t max_db_mb = 0;                 ///< database size cap, MiB; 0: none
  /// --trace-retention: the traces held in full take at most this many MiB, the oldest jobs'
  /// evicted past it (simulated again when asked for); nullopt: off, every trace kept.
  std::optional<std::uint64_t> trace_retention_mb;
  /// --lease-ms: how long a claim of a job or point holds without renewal (Store::lease()).
  std::int64_t lease_ms = 10'000;
  std::optional<std::string> healthcheck_url;  ///< --healthcheck URL: probe and exit
  bool show_help = false;
  bool show_version = false;
};

/// `smcsim backup [--db PATH] [--force] DEST`: the arguments after `backup`.
struct BackupConfig {
  std::string db = "./data/smcsim.db";  ///< the database to copy (--db, SMCSIM_DB)
  std::string dest;                     ///< where the copy goes
  bool force = false;                   ///< replace an existing DEST
  bool show_help = false;
};

/// A flag or environment value that cannot be used; the message names it.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

using EnvLookup = std::function<std::optional<std::string>(const std::string& name)>;

/// Parses argv (without argv[0]) over the environment over the defaults.
Config parse_config(const std::vector<std::string>& args, const EnvLookup& env);

/// The `--help` text.
std::string help_text();

/// Parses the arguments after `backup` (argv without argv[0] and "backup"); `--db` falls back
/// to SMCSIM_DB and is checked as the server's is. Throws ConfigError.
BackupConfig parse_backup_config(const std::vector<std::string>& args, const EnvLookup& env);

/// The `backup --help` text.
std::string backup_help_text();

}  // namespace smcsim::server
