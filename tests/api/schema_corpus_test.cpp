// The server's validation against the corpus that tests/schema/check_corpus.py checks against
// the JSON Schemas: a case is valid exactly when the server does not answer 400.
#include <gtest/gtest.h>

#include <fstream>

#include "api_util.hpp"

namespace smcsim::testing {
namespace {

using nlohmann::json;

TEST(SchemaCorpus, ServerAgreesWithTheSchemaOnEveryCase) {
  std::ifstream in(SMCSIM_SCHEMA_CORPUS);
  ASSERT_TRUE(in) << SMCSIM_SCHEMA_CORPUS;
  const json corpus = json::parse(in);
  ASSERT_GE(corpus.size(), 40u);
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db", "--workers", "1"});
  int valid = 0;
  for (const json& c : corpus) {
    const std::string target = c["target"] == "job"     ? "/v1/jobs"
                               : c["target"] == "sweep" ? "/v1/sweeps"
                                                        : "/v1/bounds";
    const HttpResponse r = http(server.port(), "POST", target, c["body"].dump());
    const bool accepted_shape = r.status != 400;
    EXPECT_EQ(accepted_shape, c["valid"].get<bool>())
        << c["name"] << ": " << r.status << " " << r.body.substr(0, 300);
    // A valid shape is either run (202/200) or refused for its values (422), never a crash.
    if (c["valid"].get<bool>()) {
      ++valid;
      EXPECT_TRUE(r.status == 202 || r.status == 200 || r.status == 422)
          << c["name"] << ": " << r.status << " " << r.body.substr(0, 300);
    }
    if (r.status == 202) {
      const std::string collection = c["target"] == "sweep" ? "/v1/sweeps/" : "/v1/jobs/";
      http(server.port(), "DELETE", collection + body_json(r)["id"].get<std::string>());
    }
  }
  EXPECT_GE(valid, 15);
}

}  // namespace
}  // namespace smcsim::testing
