// examples/python: the worked example, through the standard-library client, against the real
// binary (Debian's python3, as a user without pandas has it).
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>

#include "harness.hpp"

namespace smcsim::testing {
namespace {

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

TEST(PythonClient, TheWorkedExampleRunsAgainstALiveServer) {
  TempDir dir;
  // With a token: the client sends it on the POSTs.
  ServerProcess server({"--db", dir.path() + "/smcsim.db", "--token", "example-token"});
  const std::string out = dir.path() + "/out.txt";
  const std::string command = "SMCSIM_TOKEN=example-token timeout 240 /usr/bin/python3 '" +
                              std::string(SMCSIM_PYTHON_EXAMPLE) + "' --url http://127.0.0.1:" +
                              std::to_string(server.port()) + " --out '" + dir.path() +
                              "/plots' > '" + out + "' 2>&1";
  const int status = std::system(command.c_str());
  const std::string output = read_file(out);
  ASSERT_EQ(status, 0) << output;
  // What the script printed: the job followed to its end, the table, the search's answer.
  EXPECT_NE(output.find("end: succeeded"), std::string::npos) << output;
  EXPECT_NE(output.find("trace: 5001 samples, columns t_s, q1_rad, q2_rad, tau1_N_m, tau2_N_m"),
            std::string::npos)
      << output;
  EXPECT_NE(output.find("sufficient tau0_min = 137.5"), std::string::npos) << output;
  EXPECT_NE(output.find("search: tau0 = "), std::string::npos) << output;
  for (const char* svg : {"/plots/dashboard.svg", "/plots/sweep_tau0_search.svg"}) {
    EXPECT_TRUE(read_file(dir.path() + svg).starts_with("<?xml")) << svg;
  }
}

}  // namespace
}  // namespace smcsim::testing
