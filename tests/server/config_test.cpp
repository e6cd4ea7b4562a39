#include "config.hpp"
#include "store/store.hpp"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <map>

namespace smcsim::server {
namespace {

EnvLookup env_of(std::map<std::string, std::string> vars) {
  return [vars](const std::string& name) -> std::optional<std::string> {
    const auto it = vars.find(name);
    if (it == vars.end()) return std::nullopt;
    return it->second;
  };
}

TEST(Config, DefaultsMatchTheDocumentation) {
  const Config c = parse_config({}, env_of({}));
  EXPECT_EQ(c.host, "127.0.0.1");
  EXPECT_EQ(c.port, 8080);
  EXPECT_EQ(c.db, "./data/smcsim.db");
  EXPECT_EQ(c.workers, 2);
  EXPECT_EQ(c.queue_limit, 1000u);
  EXPECT_EQ(c.max_body, 1024u * 1024u);
  EXPECT_EQ(c.max_waiters, 64u);
  EXPECT_EQ(c.max_event_streams, 64u);
  EXPECT_TRUE(c.token.empty());
}

TEST(Config, WaiterAndStreamBoundsAreFrom1To1024) {
  const Config c = parse_config({"--max-waiters", "1", "--max-event-streams=1024"}, env_of({}));
  EXPECT_EQ(c.max_waiters, 1u);
  EXPECT_EQ(c.max_event_streams, 1024u);
  EXPECT_EQ(parse_config({}, env_of({{"SMCSIM_MAX_WAITERS", "7"}})).max_waiters, 7u);
  for (const char* bad : {"0", "1025", "x"}) {
    EXPECT_THROW(parse_config({"--max-waiters", bad}, env_of({})), ConfigError) << bad;
    EXPECT_THROW(parse_config({"--max-event-streams", bad}, env_of({})), ConfigError) << bad;
  }
}

TEST(Config, FlagsOverrideEnvironmentOverridesDefaults) {
  const Config c = parse_config({"--port", "9000", "--workers=3"},
                                env_of({{"SMCSIM_PORT", "7000"}, {"SMCSIM_DB", "/tmp/x.db"}}));
  EXPECT_EQ(c.port, 9000);
  EXPECT_EQ(c.workers, 3);
  EXPECT_EQ(c.db, "/tmp/x.db");
}

TEST(Config, BadValuesNameTheirSource) {
  try {
    parse_config({}, env_of({{"SMCSIM_WORKERS", "zero"}}));
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("SMCSIM_WORKERS"), std::string::npos);
  }
  EXPECT_THROW(parse_config({"--port", "70000"}, env_of({})), ConfigError);
  EXPECT_THROW(parse_config({"--port"}, env_of({})), ConfigError);
  EXPECT_THROW(parse_config({"--bogus"}, env_of({})), ConfigError);
}

TEST(Config, TokenReadsIsOnOrOffAndNeedsAToken) {
  EXPECT_FALSE(parse_config({}, env_of({})).token_reads);
  EXPECT_TRUE(parse_config({"--token", "t", "--token-reads", "on"}, env_of({})).token_reads);
  EXPECT_FALSE(parse_config({"--token", "t", "--token-reads", "off"}, env_of({})).token_reads);
  EXPECT_THROW(parse_config({"--token-reads", "on"}, env_of({})), ConfigError);
  EXPECT_THROW(parse_config({"--token", "t", "--token-reads", "yes"}, env_of({})), ConfigError);
}

TEST(Config, MaxDbMbIsAnIntegerOfMebibytes) {
  EXPECT_EQ(parse_config({}, env_of({})).max_db_mb, 0u);
  EXPECT_EQ(parse_config({"--max-db-mb", "64"}, env_of({})).max_db_mb, 64u);
  EXPECT_EQ(parse_config({}, env_of({{"SMCSIM_MAX_DB_MB", "8"}})).max_db_mb, 8u);
  EXPECT_THROW(parse_config({"--max-db-mb", "-1"}, env_of({})), ConfigError);
  EXPECT_THROW(parse_config({"--max-db-mb", "1.5"}, env_of({})), ConfigError);
}

// The ConfigError of parse_config, or "" when it parsed.
std::string config_error(const std::vector<std::string>& args,
                         std::map<std::string, std::string> vars = {}) {
  try {
    parse_config(args, env_of(std::move(vars)));
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Config, TraceRetentionIsMebibytesOrOff) {
  EXPECT_FALSE(parse_config({}, env_of({})).trace_retention_mb);  // default off
  EXPECT_EQ(parse_config({"--trace-retention", "512"}, env_of({})).trace_retention_mb, 512u);
  EXPECT_EQ(parse_config({"--trace-retention=1"}, env_of({})).trace_retention_mb, 1u);
  EXPECT_EQ(parse_config({}, env_of({{"SMCSIM_TRACE_RETENTION", "64"}})).trace_retention_mb, 64u);
  EXPECT_FALSE(parse_config({"--trace-retention", "off"}, env_of({})).trace_retention_mb);
  // The flag overrides the environment, "off" included.
  EXPECT_FALSE(parse_config({"--trace-retention", "off"},
                            env_of({{"SMCSIM_TRACE_RETENTION", "64"}}))
                   .trace_retention_mb);
  EXPECT_EQ(parse_config({"--trace-retention", "8"}, env_of({{"SMCSIM_TRACE_RETENTION", "off"}}))
                .trace_retention_mb,
            8u);
}

TEST(Config, BadTraceRetentionValuesNameTheFlag) {
  using ::testing::HasSubstr;
  for (const char* bad : {"0", "-1", "1.5", "", "OFF", "none", "1073741825", "12MiB"}) {
    const std::string message = config_error({"--trace-retention", bad});
    EXPECT_THAT(message, HasSubstr("--trace-retention: expected a size in MiB")) << bad;
    EXPECT_THAT(message, HasSubstr("or off, got '" + std::string(bad) + "'")) << bad;
  }
  EXPECT_THAT(config_error({}, {{"SMCSIM_TRACE_RETENTION", "lots"}}),
              HasSubstr("SMCSIM_TRACE_RETENTION: expected a size in MiB"));
  EXPECT_THAT(config_error({"--trace-retention"}), HasSubstr("--trace-retention: missing value"));
}

TEST(Config, APostgresqlUrlSelectsPostgresqlAndAnyOtherUrlIsRefusedNotTakenAsAPath) {
  using ::testing::HasSubstr;
  using ::testing::Not;
  for (const std::string url : {"postgresql://u@h/db", "postgres://u:secret@h:5432/db",
                                "postgresql:///db?host=/var/run/postgresql"}) {
    EXPECT_EQ(parse_config({"--db", url}, env_of({})).db, url);
    EXPECT_EQ(parse_config({}, env_of({{"SMCSIM_DB", url}})).db, url);
  }
  for (const std::string url :
       {"file://x", "sqlite://x", "sqlite:///abs/path.db", "mysql+pymysql://u:secret@h/db",
        "s3://bucket/key", "postgresqlx://h/db"}) {
    for (const bool from_env : {false, true}) {
      const std::string message = from_env ? config_error({}, {{"SMCSIM_DB", url}})
                                           : config_error({"--db", url});
      SCOPED_TRACE(url);
      EXPECT_THAT(message, HasSubstr(from_env ? "SMCSIM_DB" : "--db"));
      EXPECT_THAT(message, HasSubstr("is not a database smcsim can use"));
      EXPECT_THAT(message, HasSubstr("give a postgresql:// URL or the path of a SQLite database"));
      // The rest of a URL may hold a password: only the scheme is echoed.
      EXPECT_THAT(message, Not(HasSubstr("secret")));
    }
  }
  EXPECT_THAT(config_error({"--db=sqlite://x"}), HasSubstr("a sqlite:// URL"));
  // A size cap is SQLite's max_page_count: refused rather than silently ignored.
  EXPECT_THAT(config_error({"--db", "postgresql://h/db", "--max-db-mb", "10"}),
              HasSubstr("--max-db-mb: caps a SQLite database file only"));
  EXPECT_EQ(parse_config({"--db", "postgresql://h/db", "--max-db-mb", "0"}, env_of({})).max_db_mb,
            0U);
  // Paths that merely contain a colon or "://" later on are still paths.
  for (const std::string path : {"data/smcsim.db", "./a:b.db", "/tmp/x://y.db", "file:x.db",
                                 "://x", "1http://x"}) {
    EXPECT_EQ(parse_config({"--db", path}, env_of({})).db, path);
  }
}

TEST(Config, ADbUrlIsLoggedWithoutItsPassword) {
  EXPECT_EQ(redact_db_url("postgresql://smcsim:s3cr%40t@db:5432/smcsim?sslmode=require"),
            "postgresql://smcsim:***@db:5432/smcsim?sslmode=require");
  EXPECT_EQ(redact_db_url("postgresql:///db?host=/run/pg&password=hunter2&user=u"),
            "postgresql:///db?host=/run/pg&password=***&user=u");
  EXPECT_EQ(redact_db_url("host=db password=hunter2 dbname=x"), "host=db password=*** dbname=x");
  EXPECT_EQ(redact_db_url("postgresql://smcsim@db/smcsim"), "postgresql://smcsim@db/smcsim");
  EXPECT_EQ(redact_db_url("./data/smcsim.db"), "./data/smcsim.db");
}

TEST(Config, BackupTakesDbForceAndOneDestination) {
  const BackupConfig c = parse_backup_config({"--db", "/srv/live.db", "--force", "/b/copy.db"},
                                             env_of({}));
  EXPECT_EQ(c.db, "/srv/live.db");
  EXPECT_EQ(c.dest, "/b/copy.db");
  EXPECT_TRUE(c.force);
  const BackupConfig d = parse_backup_config({"copy.db"}, env_of({{"SMCSIM_DB", "/e.db"}}));
  EXPECT_EQ(d.db, "/e.db");
  EXPECT_EQ(d.dest, "copy.db");
  EXPECT_FALSE(d.force);
  EXPECT_EQ(parse_backup_config({"--db=x.db", "--", "-odd.db"}, env_of({})).dest, "-odd.db");
  EXPECT_EQ(parse_backup_config({"copy.db"}, env_of({})).db, "./data/smcsim.db");
  EXPECT_TRUE(parse_backup_config({"--help"}, env_of({})).show_help);
}

TEST(Config, BackupUsageErrorsSayWhatIsWrong) {
  using ::testing::HasSubstr;
  const auto error = [](const std::vector<std::string>& args,
                        std::map<std::string, std::string> vars = {}) -> std::string {
    try {
      parse_backup_config(args, env_of(std::move(vars)));
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_THAT(error({}), HasSubstr("missing DEST"));
  EXPECT_THAT(error({"--db", "x.db"}), HasSubstr("missing DEST"));
  EXPECT_THAT(error({"a.db", "b.db"}), HasSubstr("one DEST expected"));
  EXPECT_THAT(error({"--db"}), HasSubstr("--db: missing value"));
  EXPECT_THAT(error({"--bogus", "a.db"}), HasSubstr("unknown argument '--bogus'"));
  EXPECT_THAT(error({"--db", "postgresql://h/db", "a.db"}), HasSubstr("back up a PostgreSQL "
                                                                     "database with pg_dump"));
  EXPECT_THAT(error({"a.db"}, {{"SMCSIM_DB", "sqlite://x"}}), HasSubstr("SMCSIM_DB"));
  EXPECT_THAT(error({"a.db"}, {{"SMCSIM_DB", "postgres://h/db"}}), HasSubstr("SMCSIM_DB: backup"));
  // The subcommand goes first; after server flags it is an error that says so.
  EXPECT_THAT(config_error({"--db", "x.db", "backup"}), HasSubstr("must be the first argument"));
}

TEST(Config, HelpListsEveryFlagAndVariable) {
  const std::string help = help_text();
  for (const char* word :
       {"--host", "--port", "--db", "--workers", "--queue-limit", "--max-body", "--token",
        "--max-db-mb", "--trace-retention MIB|off", "--max-waiters", "--max-event-streams",
        "SMCSIM_MAX_WAITERS", "SMCSIM_MAX_EVENT_STREAMS", "--healthcheck", "SMCSIM_HOST", "SMCSIM_PORT",
        "SMCSIM_DB", "SMCSIM_WORKERS", "SMCSIM_QUEUE_LIMIT", "SMCSIM_MAX_BODY", "SMCSIM_TOKEN",
        "SMCSIM_MAX_DB_MB", "SMCSIM_TRACE_RETENTION", "smcsim backup"}) {
    EXPECT_NE(help.find(word), std::string::npos) << word;
  }
  const std::string backup = backup_help_text();
  for (const char* word : {"Usage: smcsim backup", "--db PATH", "--force", "SMCSIM_DB", "DEST",
                           "integrity_check", "Exit status"}) {
    EXPECT_NE(backup.find(word), std::string::npos) << word;
  }
}

}  // namespace
}  // namespace smcsim::server
