// The README's curl walk-through, run as written against a real server, so it cannot rot.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "harness.hpp"

namespace smcsim::testing {
namespace {

std::string walkthrough() {
  std::ifstream in(SMCSIM_README);
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  const auto begin = text.find("<!-- walkthrough:begin -->");
  const auto end = text.find("<!-- walkthrough:end -->");
  if (begin == std::string::npos || end == std::string::npos) return "";
  std::string block = text.substr(begin, end - begin);
  block = block.substr(block.find("```sh\n") + 6);
  return block.substr(0, block.rfind("```"));
}

void replace_all(std::string& s, const std::string& from, const std::string& to) {
  for (auto at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size())) {
    s.replace(at, from.size(), to);
  }
}

TEST(Readme, WalkthroughRuns) {
  std::string script = walkthrough();
  ASSERT_NE(script.find("curl"), std::string::npos) << "no walk-through found in the README";
  TempDir dir;
  ServerProcess server({"--db", dir.path() + "/smcsim.db"});
  replace_all(script, "http://127.0.0.1:8080", "http://127.0.0.1:" + std::to_string(server.port()));
  {
    std::ofstream out(dir.path() + "/walkthrough.sh");
    out << "set -euo pipefail\ncd '" << dir.path() << "'\n" << script;
  }
  const std::string command =
      "timeout 120 bash '" + dir.path() + "/walkthrough.sh' > '" + dir.path() + "/out.txt' 2>&1";
  const int status = std::system(command.c_str());
  std::ifstream out_file(dir.path() + "/out.txt");
  std::stringstream output;
  output << out_file.rdbuf();
  ASSERT_EQ(status, 0) << output.str();
  EXPECT_NE(output.str().find("\"status\":\"succeeded\""), std::string::npos) << output.str();
  EXPECT_NE(output.str().find("tau0_min"), std::string::npos) << output.str();
  std::ifstream csv(dir.path() + "/trace.csv");
  std::string header;
  std::getline(csv, header);
  EXPECT_EQ(header, "t_s,q1_rad,q2_rad,tau1_N_m,tau2_N_m");
  int rows = 0;
  for (std::string line; std::getline(csv, line);) ++rows;
  EXPECT_EQ(rows, 5001);
  std::ifstream svg(dir.path() + "/dashboard.svg");
  std::string first_line;
  std::getline(svg, first_line);
  EXPECT_EQ(first_line, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>");
}

}  // namespace
}  // namespace smcsim::testing
