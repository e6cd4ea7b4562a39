#include "config.hpp"

#include <cctype>
#include <charconv>
#include <limits>

#include "store/store.hpp"

namespace smcsim::server {
namespace {

struct Option {
  const char* flag;
  const char* env;
  const char* value_name;
  const char* help;
};

// One table drives parsing and --help, so the two cannot disagree.
constexpr Option kOptions[] = {
    {"--host", "SMCSIM_HOST", "ADDR", "address to listen on (default 127.0.0.1)"},
    {"--port", "SMCSIM_PORT", "N", "TCP port, 0 for any free one (default 8080)"},
    {"--db", "SMCSIM_DB", "PATH|URL",
     "SQLite database file, created if missing (default ./data/smcsim.db), or a PostgreSQL "
     "database as a libpq URI, postgresql://user@host:port/dbname"},
    {"--workers", "SMCSIM_WORKERS", "N", "simulation worker threads (nice 10), 1..64 (default 2)"},
    {"--queue-limit", "SMCSIM_QUEUE_LIMIT", "N",
     "queued jobs before POST answers 503 (default 1000)"},
    {"--max-active-sweeps", "SMCSIM_MAX_ACTIVE_SWEEPS", "N",
     "sweeps and studies queued or running at once before POST /v1/sweeps answers 503 "
     "(default 8)"},
    {"--max-queued-simulations", "SMCSIM_MAX_QUEUED_SIMULATIONS", "N",
     "simulations still to run across active sweeps before POST /v1/sweeps answers 503 "
     "(default 1000000)"},
    {"--max-body", "SMCSIM_MAX_BODY", "BYTES", "largest request body accepted (default 1048576)"},
    {"--max-waiters", "SMCSIM_MAX_WAITERS", "N",
     "GET /v1/jobs/{id}?wait= and /v1/sweeps/{id}?wait= requests waiting at once before 503, "
     "1..1024; the HTTP pool may start N threads more for them (default 64)"},
    {"--max-event-streams", "SMCSIM_MAX_EVENT_STREAMS", "N",
     "open GET .../events streams (Server-Sent Events) before 503, 1..1024; the HTTP pool "
     "may start N threads more for them (default 64)"},
    {"--token", "SMCSIM_TOKEN", "TOKEN",
     "require 'Authorization: Bearer TOKEN' on mutating requests"},
    {"--token-reads", "SMCSIM_TOKEN_READS", "on|off",
     "with on, every request but the health probes (/healthz, /livez, /readyz) needs the "
     "--token too: a server on a shared network (default off)"},
    {"--max-db-mb", "SMCSIM_MAX_DB_MB", "MIB",
     "cap the database at MIB MiB; writes beyond it fail with 507 (default 0: no cap)"},
    {"--trace-retention", "SMCSIM_TRACE_RETENTION", "MIB|off",
     "keep finished jobs' traces in at most MIB MiB: past it the oldest are evicted (specs "
     "and metrics stay) and simulated again when asked for; a full database evicts too "
     "(default off)"},
    {"--lease-ms", "SMCSIM_LEASE_MS", "MS",
     "how long a claim of a job or sweep point holds unrenewed, 300..600000: a node renews its "
     "claims every third of it, and the work of a node that died or stalled is run again by "
     "another after it (default 10000)"},
};

long long parse_integer(const std::string& name, const std::string& text, long long lo,
                        long long hi) {
  long long value = 0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, value);
  if (ec != std::errc{} || ptr != end || value < lo || value > hi) {
    throw ConfigError(name + ": expected an integer in [" + std::to_string(lo) + ", " +
                      std::to_string(hi) + "], got '" + text + "'");
  }
  return value;
}

// `scheme://...` (RFC 3986 scheme): a connection URL, which would otherwise be taken as a
// relative path and create a directory named after the scheme.
bool is_url(const std::string& value) {
  const auto sep = value.find("://");
  if (sep == std::string::npos || sep == 0) return false;
  if (!std::isalpha(static_cast<unsigned char>(value[0]))) return false;
  for (std::size_t i = 1; i < sep; ++i) {
    const auto c = static_cast<unsigned char>(value[i]);
    if (!std::isalnum(c) && c != '+' && c != '-' && c != '.') return false;
  }
  return true;
}

std::string check_db(const std::string& name, const std::string& value) {
  if (value.empty()) throw ConfigError(name + ": must not be empty");
  if (is_url(value) && !is_postgres_url(value)) {
    // Only the scheme is echoed: the rest of a connection URL may hold a password.
    throw ConfigError(name + ": a " + value.substr(0, value.find("://")) +
                      ":// URL is not a database smcsim can use; give a postgresql:// URL or "
                      "the path of a SQLite database file, e.g. ./data/smcsim.db");
  }
  return value;
}

// The backup subcommand copies a SQLite file; PostgreSQL has its own tools for that.
std::string check_db_path(const std::string& name, const std::string& value) {
  const std::string db = check_db(name, value);
  if (is_postgres_url(db)) {
    throw ConfigError(name + ": backup copies a SQLite database file; back up a PostgreSQL "
                             "database with pg_dump or pg_basebackup");
  }
  return db;
}

void apply(Config& config, const std::string& flag, const std::string& name,
           const std::string& value) {
  if (flag == "--host") {
    if (value.empty()) throw ConfigError(name + ": must not be empty");
    config.host = value;
  } else if (flag == "--port") {
    config.port = static_cast<int>(parse_integer(name, value, 0, 65535));
  } else if (flag == "--db") {
    config.db = check_db(name, value);
  } else if (flag == "--workers") {
    config.workers = static_cast<int>(parse_integer(name, value, 1, 64));
  } else if (flag == "--queue-limit") {
    config.queue_limit = static_cast<std::size_t>(parse_integer(name, value, 1, 1'000'000));
  } else if (flag == "--max-active-sweeps") {
    config.max_active_sweeps = static_cast<std::size_t>(parse_integer(name, value, 1, 10'000));
  } else if (flag == "--max-queued-simulations") {
    config.max_queued_simulations = parse_integer(name, value, 1, 1'000'000'000);
  } else if (flag == "--max-body") {
    config.max_body = static_cast<std::size_t>(parse_integer(name, value, 1024, 64LL << 20));
  } else if (flag == "--max-waiters") {
    config.max_waiters = static_cast<std::size_t>(parse_integer(name, value, 1, 1024));
  } else if (flag == "--max-event-streams") {
    config.max_event_streams = static_cast<std::size_t>(parse_integer(name, value, 1, 1024));
  } else if (flag == "--lease-ms") {
    config.lease_ms = parse_integer(name, value, 300, 600'000);
  } else if (flag == "--token") {
    config.token = value;
  } else if (flag == "--token-reads") {
    if (value != "on" && value != "off") throw ConfigError(name + ": expected on or off");
    config.token_reads = value == "on";
  } else if (flag == "--max-db-mb") {
    config.max_db_mb = static_cast<std::uint64_t>(parse_integer(name, value, 0, 1LL << 30));
  } else if (flag == "--trace-retention") {
    if (value == "off") {
      config.trace_retention_mb.reset();
      return;
    }
    // 0 is refused rather than read as "off" (as --max-db-mb's 0 is) or as "keep nothing":
    // either reading would surprise someone.
    long long mib = 0;
    const char* end = value.data() + value.size();
    const auto [ptr, ec] = std::from_chars(value.data(), end, mib);
    if (ec != std::errc{} || ptr != end || mib < 1 || mib > (1LL << 30)) {
      throw ConfigError(name + ": expected a size in MiB in [1, " + std::to_string(1LL << 30) +
                        "] or off, got '" + value + "'");
    }
    config.trace_retention_mb = static_cast<std::uint64_t>(mib);
  }
}

}  // namespace

Config parse_config(const std::vector<std::string>& args, const EnvLookup& env) {
  Config config;
  for (const Option& o : kOptions) {
    if (const auto value = env(o.env)) apply(config, o.flag, o.env, *value);
  }
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (arg == "-h" || arg == "--help") {
      config.show_help = true;
      continue;
    }
    if (arg == "--version") {
      config.show_version = true;
      continue;
    }
    std::string flag = arg;
    std::optional<std::string> value;
    if (const auto eq = arg.find('='); arg.rfind("--", 0) == 0 && eq != std::string::npos) {
      flag = arg.substr(0, eq);
      value = arg.substr(eq + 1);
    }
    const auto next_value = [&]() -> std::string {
      if (value) return *value;
      if (i + 1 >= args.size()) throw ConfigError(flag + ": missing value");
      return args[++i];
    };
    if (flag == "--healthcheck") {
      config.healthcheck_url = next_value();
      continue;
    }
    bool known = false;
    for (const Option& o : kOptions) {
      if (flag == o.flag) {
        apply(config, o.flag, o.flag, next_value());
        known = true;
        break;
      }
    }
    if (!known && arg == "backup") {
      throw ConfigError("'backup' must be the first argument: smcsim backup [--db PATH] DEST");
    }
    if (!known) throw ConfigError("unknown argument '" + arg + "' (see --help)");
  }
  if (config.token_reads && config.token.empty()) {
    throw ConfigError("--token-reads: needs --token (the token reads are checked against)");
  }
  if (is_postgres_url(config.db) && config.max_db_mb > 0) {
    throw ConfigError("--max-db-mb: caps a SQLite database file only; a PostgreSQL database's "
                      "room is its server's to manage");
  }
  return config;
}

std::string help_text() {
  std::string text =
      "Usage: smcsim [OPTIONS]\n"
      "       smcsim --healthcheck URL\n"
      "       smcsim backup [--db PATH] [--force] DEST   (see smcsim backup --help)\n\n"
      "Sliding-mode control simulation server for a planar two-link arm. Jobs are POSTed to\n"
      "/v1/jobs and parameter sweeps to /v1/sweeps; both run on a pool of worker threads and\n"
      "are stored in SQLite (a file) or PostgreSQL.\n\n"
      "Options (each flag falls back to the environment variable shown):\n";
  for (const Option& o : kOptions) {
    std::string left = std::string("  ") + o.flag + " " + o.value_name;
    left.resize(std::max<std::size_t>(left.size() + 1, 26), ' ');
    text += left + o.help + " [" + o.env + "]\n";
  }
  text +=
      "  --healthcheck URL       GET URL (e.g. http://127.0.0.1:8080/healthz), exit 0 on 2xx\n"
      "  -h, --help              show this help and exit\n"
      "  --version               print the version and git commit and exit\n\n"
      "Subcommands:\n"
      "  backup DEST             copy the database to DEST while the server runs\n";
  return text;
}

BackupConfig parse_backup_config(const std::vector<std::string>& args, const EnvLookup& env) {
  BackupConfig config;
  if (const auto value = env("SMCSIM_DB")) config.db = check_db_path("SMCSIM_DB", *value);
  std::vector<std::string> positional;
  bool options_done = false;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (options_done || arg.empty() || arg[0] != '-' || arg == "-") {
      positional.push_back(arg);
    } else if (arg == "--") {
      options_done = true;
    } else if (arg == "-h" || arg == "--help") {
      config.show_help = true;
    } else if (arg == "--force") {
      config.force = true;
    } else if (arg == "--db") {
      if (i + 1 >= args.size()) throw ConfigError("--db: missing value");
      config.db = check_db_path("--db", args[++i]);
    } else if (arg.rfind("--db=", 0) == 0) {
      config.db = check_db_path("--db", arg.substr(5));
    } else {
      throw ConfigError("backup: unknown argument '" + arg + "' (see smcsim backup --help)");
    }
  }
  if (config.show_help) return config;
  if (positional.empty()) {
    throw ConfigError("backup: missing DEST, the file to write (see smcsim backup --help)");
  }
  if (positional.size() > 1) {
    throw ConfigError("backup: one DEST expected, got '" + positional[0] + "' and '" +
                      positional[1] + "'");
  }
  if (positional[0].empty()) throw ConfigError("backup: DEST must not be empty");
  config.dest = positional[0];
  return config;
}

std::string backup_help_text() {
  return "Usage: smcsim backup [--db PATH] [--force] DEST\n\n"
         "Copies the SQLite database PATH to the file DEST with SQLite's online backup API.\n"
         "Safe while a server is running on PATH: it keeps serving and writing meanwhile.\n"
         "The copy is written to DEST.tmp-XXXXXX in DEST's directory, must pass\n"
         "PRAGMA integrity_check, is fsynced and then renamed over DEST, so DEST is never\n"
         "left half-written. Start a server on it with smcsim --db DEST.\n\n"
         "Options:\n"
         "  --db PATH    the database to copy (default ./data/smcsim.db) [SMCSIM_DB]\n"
         "  --force      replace DEST if it exists (refused otherwise)\n"
         "  -h, --help   show this help and exit\n\n"
         "Prints one line: pages, bytes and seconds. Exit status: 0 copied, 1 failed (the\n"
         "message says why: PATH missing or not a database, DEST exists or is open, the\n"
         "check failed, ...), 2 usage error.\n";
}

}  // namespace smcsim::server
