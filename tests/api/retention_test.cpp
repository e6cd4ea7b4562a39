// --trace-retention: past the cap the oldest jobs' traces are evicted (specs and metrics stay),
// and asking for one simulates the job again: the same bytes as before eviction, marked
// X-Trace-Resimulated, with X-Trace-Software when another version stored it and
// X-Trace-Differs when the samples are not the stored ones. A full database evicts too,
// rather than failing new jobs with 507.
#include <gtest/gtest.h>
#include <signal.h>
#include <sqlite3.h>

#include <string>
#include <vector>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

// One statement on the database file of a stopped server; `blob`, when given, is bound to ?1.
void sql(const std::string& path, const std::string& statement,
         const std::string* blob = nullptr) {
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* stmt = nullptr;
  ASSERT_EQ(sqlite3_prepare_v2(db, statement.c_str(), -1, &stmt, nullptr), SQLITE_OK)
      << sqlite3_errmsg(db);
  if (blob) {
    sqlite3_bind_blob(stmt, 1, blob->data(), static_cast<int>(blob->size()), SQLITE_TRANSIENT);
  }
  EXPECT_EQ(sqlite3_step(stmt), SQLITE_DONE) << sqlite3_errmsg(db);
  sqlite3_finalize(stmt);
  sqlite3_close(db);
}

// The stored trace header of job `id` (a BLOB).
std::string trace_header(const std::string& path, const std::string& id) {
  sqlite3* db = nullptr;
  EXPECT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
  sqlite3_stmt* stmt = nullptr;
  sqlite3_prepare_v2(db,
                     "SELECT header FROM traces WHERE job_seq = (SELECT seq FROM jobs WHERE id = ?)",
                     -1, &stmt, nullptr);
  sqlite3_bind_text(stmt, 1, id.c_str(), -1, SQLITE_TRANSIENT);
  std::string header;
  if (sqlite3_step(stmt) == SQLITE_ROW) {
    header.assign(static_cast<const char*>(sqlite3_column_blob(stmt, 0)),
                  static_cast<std::size_t>(sqlite3_column_bytes(stmt, 0)));
  }
  sqlite3_finalize(stmt);
  sqlite3_close(db);
  return header;
}

// Flips a bit of the stored checksum of job `id`'s trace: what a core whose rounding changed
// since the trace was stored sees.
void alter_checksum(const std::string& path, const std::string& id) {
  std::string header = trace_header(path, id);
  ASSERT_EQ(header.size(), 36u);
  header[28] = static_cast<char>(header[28] ^ 1);  // the checksum's low byte
  sql(path,
      "UPDATE traces SET header = ?1 WHERE job_seq = (SELECT seq FROM jobs WHERE id = '" + id + "')",
      &header);
}

// The value of an unlabelled (or fully labelled) sample line of /metrics, or -1.
double metric(int port, const std::string& name) {
  const std::string text = http(port, "GET", "/metrics").body;
  const std::size_t at = text.find("\n" + name + " ");
  if (at == std::string::npos) return -1;
  return std::stod(text.substr(at + name.size() + 2));
}

TEST(TraceRetention, EvictedTracesAreSimulatedAgainAndServedAsTheyWereStored) {
  TempDir dir;
  const std::string db = dir.path() + "/smcsim.db";
  // The first job's trace and a streamed one (20 s: 340,017 values), fetched while stored.
  // ?every=1 keeps the later request, which has none, out of the response cache.
  std::string first;
  std::string streamed;
  std::string tampered;
  std::string canceled;
  std::string canceled_csv;
  std::string newest;
  json first_job;
  std::string first_json;
  std::string first_csv;
  std::string streamed_csv;
  std::string tampered_etag;
  {
    ServerProcess server({"--db", db, "--trace-retention", "1"});
    const int port = server.port();
    EXPECT_EQ(metric(port, "smcsim_trace_retention_bytes"), 1 << 20);
    first = submit(port, R"({"name": "first"})");
    first_job = wait_for(port, first);
    ASSERT_EQ(first_job["status"], "succeeded");
    const HttpResponse stored = http(port, "GET", "/v1/jobs/" + first + "/trace?every=1");
    ASSERT_EQ(stored.status, 200);
    EXPECT_EQ(stored.header("x-trace-resimulated"), "");
    first_json = stored.body;
    first_csv =
        http(port, "GET", "/v1/jobs/" + first + "/trace?format=csv&channels=t,tau1&every=1").body;
    // A canceled run: its samples are the first of a run of 2e6 periods, which the
    // re-simulation must not run to its end.
    canceled = submit(port, R"({"name": "canceled", "simulation": {"duration": 2000, )"
                            R"("substeps": 1, "record_every": 100}})");
    wait_until([&] { return get_job(port, canceled).value("progress", 0.0) >= 0.005; });
    EXPECT_EQ(http(port, "DELETE", "/v1/jobs/" + canceled).status, 202);
    ASSERT_EQ(wait_for(port, canceled)["status"], "canceled");
    const HttpResponse prefix =
        http(port, "GET", "/v1/jobs/" + canceled + "/trace?format=csv&every=1");
    ASSERT_EQ(prefix.status, 200);
    EXPECT_EQ(prefix.header("x-trace-complete"), "false");
    canceled_csv = prefix.body;
    EXPECT_GE(get_job(port, canceled)["samples"].get<int>(), 10);
    streamed = submit(port, R"({"name": "20 s", "simulation": {"duration": 20}})");
    ASSERT_EQ(wait_for(port, streamed)["status"], "succeeded");
    const HttpResponse big =
        http(port, "GET", "/v1/jobs/" + streamed + "/trace?format=csv&every=1");
    ASSERT_EQ(big.status, 200);
    EXPECT_EQ(big.header("transfer-encoding"), "chunked");
    streamed_csv = big.body;
    tampered = submit(port, R"({"name": "tampered", "controller": {"boundary_layer": 0.05}})");
    ASSERT_EQ(wait_for(port, tampered)["status"], "succeeded");
    tampered_etag = http(port, "GET", "/v1/jobs/" + tampered + "/trace").header("etag");
    EXPECT_EQ(metric(port, "smcsim_traces_evicted_total"), 0);

    // About 62 kB each: 30 paper jobs are 1.8 times the 1 MiB cap.
    std::vector<std::string> ids;
    for (int i = 0; i < 30; ++i) {
      ids.push_back(submit(port, R"({"name": "filler )" + std::to_string(i) + R"("})"));
    }
    for (const std::string& id : ids) ASSERT_EQ(wait_for(port, id)["status"], "succeeded");
    newest = ids.back();
    EXPECT_GE(metric(port, "smcsim_traces_evicted_total"), 3);
    EXPECT_LE(metric(port, "smcsim_trace_bytes"), 1 << 20);
    EXPECT_GT(metric(port, "smcsim_trace_bytes"), 1 << 19);

    // The first job: its spec and metrics as they were, its trace simulated again, byte for
    // byte the answer served from the store.
    const json after = get_job(port, first);
    EXPECT_EQ(after["metrics"], first_job["metrics"]);
    EXPECT_EQ(after["spec"], first_job["spec"]);
    EXPECT_EQ(after["samples"], 5001);
    const HttpResponse again = http(port, "GET", "/v1/jobs/" + first + "/trace");
    ASSERT_EQ(again.status, 200) << again.body;
    EXPECT_EQ(again.header("x-trace-resimulated"), "true");
    EXPECT_EQ(again.header("x-trace-software"), "");  // this version stored it
    EXPECT_EQ(again.header("x-trace-differs"), "");
    EXPECT_EQ(again.header("x-trace-complete"), "true");
    EXPECT_TRUE(again.body == first_json) << "the re-simulated trace differs from the stored one";
    const HttpResponse csv =
        http(port, "GET", "/v1/jobs/" + first + "/trace?format=csv&channels=t,tau1");
    EXPECT_EQ(csv.header("x-trace-resimulated"), "true");
    EXPECT_TRUE(csv.body == first_csv);
    // The canceled run's prefix, simulated again only as far as it went.
    const HttpResponse again_prefix =
        http(port, "GET", "/v1/jobs/" + canceled + "/trace?format=csv");
    ASSERT_EQ(again_prefix.status, 200);
    EXPECT_EQ(again_prefix.header("x-trace-resimulated"), "true");
    EXPECT_EQ(again_prefix.header("x-trace-complete"), "false");
    EXPECT_EQ(again_prefix.header("x-trace-differs"), "");
    EXPECT_TRUE(again_prefix.body == canceled_csv);
    // Streamed, one pass per channel of a single re-simulation.
    const HttpResponse big_again = http(port, "GET", "/v1/jobs/" + streamed + "/trace?format=csv");
    ASSERT_EQ(big_again.status, 200);
    EXPECT_EQ(big_again.header("transfer-encoding"), "chunked");
    EXPECT_EQ(big_again.header("x-trace-resimulated"), "true");
    EXPECT_TRUE(big_again.body == streamed_csv);
    const HttpResponse big_json = http(port, "GET", "/v1/jobs/" + streamed + "/trace");
    ASSERT_EQ(big_json.status, 200);
    const json parsed = body_json(big_json);
    ASSERT_TRUE(parsed.is_object());
    EXPECT_EQ(parsed["samples"], 20001);
    EXPECT_EQ(parsed["channels"]["tau2"].size(), 20001u);
    // Plots and the report draw from the re-simulation too.
    for (const std::string path : {"/plots/dashboard.svg", "/plots/spectrum.svg", "/report"}) {
      const HttpResponse r = http(port, "GET", "/v1/jobs/" + first + path);
      EXPECT_EQ(r.status, 200) << path << ": " << r.body;
      EXPECT_EQ(r.header("x-trace-resimulated"), "true") << path;
    }
    const HttpResponse compare =
        http(port, "GET", "/v1/plots/compare.svg?kind=torques&jobs=" + first + "," + newest);
    EXPECT_EQ(compare.status, 200);
    EXPECT_EQ(compare.header("x-trace-resimulated"), "true");
    // The newest trace is held: served from the store, unmarked.
    const HttpResponse held = http(port, "GET", "/v1/jobs/" + newest + "/trace");
    EXPECT_EQ(held.status, 200);
    EXPECT_EQ(held.header("x-trace-resimulated"), "");
    EXPECT_GE(metric(port, "smcsim_traces_resimulated_total{result=\"identical\"}"), 3);
    EXPECT_EQ(metric(port, "smcsim_traces_resimulated_total{result=\"differs\"}"), 0);
    EXPECT_EQ(server.stop(SIGTERM), 0);
  }

  // Another version stored the first job (and an unknown one the 20 s job); the tampered job's
  // stored checksum stands for a core whose rounding changed since.
  sql(db,
      "UPDATE jobs SET software = '0.0.1-test', software_commit = NULL WHERE id = '" + first + "'");
  sql(db, "UPDATE jobs SET software = NULL WHERE id = '" + streamed + "'");
  alter_checksum(db, tampered);

  ServerProcess server({"--db", db, "--trace-retention", "1"});
  const int port = server.port();
  const HttpResponse older = http(port, "GET", "/v1/jobs/" + first + "/trace");
  ASSERT_EQ(older.status, 200);
  EXPECT_EQ(older.header("x-trace-resimulated"), "true");
  const std::string software = older.header("x-trace-software");
  EXPECT_EQ(software.rfind("0.0.1-test; resimulated-by=", 0), 0u) << software;
  EXPECT_GT(software.size(), std::string("0.0.1-test; resimulated-by=").size());
  EXPECT_EQ(older.header("x-trace-differs"), "");  // same checksum: the same samples
  EXPECT_TRUE(older.body == first_json);
  const HttpResponse plot = http(port, "GET", "/v1/jobs/" + first + "/plots/torques.svg");
  EXPECT_EQ(plot.status, 200);
  EXPECT_EQ(plot.header("x-trace-software"), software);
  const HttpResponse unknown =
      http(port, "GET", "/v1/jobs/" + streamed + "/trace?channels=t,q1");
  ASSERT_EQ(unknown.status, 200);
  EXPECT_EQ(unknown.header("x-trace-software").rfind("unknown; resimulated-by=", 0), 0u)
      << unknown.header("x-trace-software");

  const HttpResponse differs = http(port, "GET", "/v1/jobs/" + tampered + "/trace");
  ASSERT_EQ(differs.status, 200);
  EXPECT_EQ(differs.header("x-trace-resimulated"), "true");
  EXPECT_EQ(differs.header("x-trace-differs"), "true");
  EXPECT_EQ(differs.header("x-trace-software"), "");  // same version, yet not the same samples
  // Its own validator: it never passes for the original's.
  EXPECT_NE(differs.header("etag"), tampered_etag);
  EXPECT_EQ(differs.header("etag").rfind(tampered_etag.substr(0, tampered_etag.size() - 1), 0), 0u)
      << differs.header("etag");
  EXPECT_NE(server.log().find("differs from the one stored"), std::string::npos) << server.log();
  EXPECT_EQ(metric(port, "smcsim_traces_resimulated_total{result=\"differs\"}"), 1);
}

// A stored trace keeps q and dq as differences to a prediction and recomputes the rest, so a
// build whose replay rounds differently decodes an older build's trace to other doubles. Such a
// trace (here: its checksum altered, as a changed replay would see it) is simulated again and
// served marked, never as a 500 or a stream cut at its last block; a trace of another build that
// decodes is served from the store as it is.
TEST(TraceRetention, AStoredTraceThatDoesNotDecodeInThisBuildIsSimulatedAgain) {
  TempDir dir;
  const std::string db = dir.path() + "/smcsim.db";
  std::string broken;
  std::string intact;
  std::string broken_json;
  std::string intact_json;
  {
    ServerProcess server({"--db", db});
    const int port = server.port();
    broken = submit(port, R"({"name": "broken", "controller": {"boundary_layer": 0.05}})");
    intact = submit(port, R"({"name": "intact"})");
    ASSERT_EQ(wait_for(port, broken)["status"], "succeeded");
    ASSERT_EQ(wait_for(port, intact)["status"], "succeeded");
    broken_json = http(port, "GET", "/v1/jobs/" + broken + "/trace").body;
    intact_json = http(port, "GET", "/v1/jobs/" + intact + "/trace").body;
    EXPECT_EQ(server.stop(SIGTERM), 0);
  }
  sql(db, "UPDATE jobs SET software_commit = 'an-older-build' WHERE id IN ('" + broken + "', '" +
              intact + "')");
  alter_checksum(db, broken);

  ServerProcess server({"--db", db});
  const int port = server.port();
  const HttpResponse again = http(port, "GET", "/v1/jobs/" + broken + "/trace");
  ASSERT_EQ(again.status, 200) << again.body;
  EXPECT_EQ(again.header("x-trace-resimulated"), "true");
  // The samples are the run's (the core is deterministic), but nothing proves it against the
  // altered checksum: marked as differing.
  EXPECT_EQ(again.header("x-trace-differs"), "true");
  EXPECT_TRUE(again.body == broken_json);
  EXPECT_NE(server.log().find("does not decode in this build"), std::string::npos) << server.log();
  for (const std::string path : {"/trace?format=csv&channels=t,tau1", "/plots/torques.svg"}) {
    const HttpResponse r = http(port, "GET", "/v1/jobs/" + broken + path);
    EXPECT_EQ(r.status, 200) << path << ": " << r.body.substr(0, 300);
    EXPECT_EQ(r.header("x-trace-resimulated"), "true") << path;
  }
  const HttpResponse stored = http(port, "GET", "/v1/jobs/" + intact + "/trace");
  ASSERT_EQ(stored.status, 200);
  EXPECT_EQ(stored.header("x-trace-resimulated"), "");
  EXPECT_TRUE(stored.body == intact_json);
  // One re-simulation per answer: the JSON, the CSV and the plot.
  EXPECT_EQ(metric(port, "smcsim_traces_resimulated_total{result=\"differs\"}"), 3);
}

TEST(TraceRetention, AFullDatabaseEvictsTheOldestTracesInsteadOfFailingJobs) {
  TempDir dir;
  // As DiskFull's, with a smaller cap: 1 MiB holds a few 40 s traces (40,001 samples, about
  // 0.28 MB stored each), and without a retention the next job ends failed with 507. A
  // retention above the cap leaves all eviction to the full database.
  const std::string body = R"({"simulation": {"duration": 40}})";
  ServerProcess server({"--db", dir.path() + "/smcsim.db", "--max-db-mb", "1", "--workers", "1",
                        "--trace-retention", "64"});
  const int port = server.port();
  std::vector<std::string> ids;
  int after_first_eviction = 0;
  for (int i = 0; i < 20 && after_first_eviction < 4; ++i) {
    const HttpResponse r = post_job(port, body);
    ASSERT_EQ(r.status, 202) << "job " << i << ": " << r.body;
    ids.push_back(body_json(r)["id"]);
    const json job = wait_for(port, ids.back());
    ASSERT_EQ(job["status"], "succeeded") << "job " << i << ": " << job.dump();
    if (metric(port, "smcsim_traces_evicted_total") > 0) ++after_first_eviction;
  }
  // The first eviction is where a job would have failed; four have succeeded from there on.
  ASSERT_EQ(after_first_eviction, 4) << "20 40-second jobs fitted into 1 MiB";
  EXPECT_GE(metric(port, "smcsim_traces_evicted_total"), 4);
  EXPECT_LE(metric(port, "smcsim_trace_bytes"), 1 << 20);
  EXPECT_NE(server.log().find("the database is full; evicted the oldest traces"),
            std::string::npos);
  EXPECT_EQ(server.log().find("could not store the result"), std::string::npos) << server.log();
  // The oldest trace, simulated again; the newest, from the store.
  const HttpResponse oldest = http(port, "GET", "/v1/jobs/" + ids.front() + "/trace?channels=t,q1");
  EXPECT_EQ(oldest.status, 200);
  EXPECT_EQ(oldest.header("x-trace-resimulated"), "true");
  const HttpResponse newest = http(port, "GET", "/v1/jobs/" + ids.back() + "/trace?channels=t,q1");
  EXPECT_EQ(newest.status, 200);
  EXPECT_EQ(newest.header("x-trace-resimulated"), "");
  EXPECT_EQ(body_json(oldest)["channels"], body_json(newest)["channels"]);  // the same spec
  EXPECT_EQ(http(port, "GET", "/readyz").status, 200);
}

}  // namespace
}  // namespace smcsim::testing
