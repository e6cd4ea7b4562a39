// The numerical core links Eigen only and does no I/O. This test reads every file of core/ and
// allows only an explicit list of includes: any new dependency has to be added here on purpose.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <string>

namespace {

const std::set<std::string> kAllowedSystemHeaders = {
    "algorithm", "array",   "charconv", "cmath",      "cstddef",   "cstdint",  "cstring",
    "functional", "limits", "memory",   "numbers",    "optional",  "span",     "stdexcept",
    "string",    "string_view", "utility", "variant",  "vector",    "Eigen/Core", "Eigen/LU",
    "complex",   "unsupported/Eigen/FFT",
};

TEST(CorePurity, IncludesOnlyEigenAndNonIoStandardHeaders) {
  const std::regex include_line(R"(^\s*#\s*include\s*([<"])([^>"]+)[>"])");
  int files = 0;
  for (const auto& entry : std::filesystem::recursive_directory_iterator(SMCSIM_CORE_DIR)) {
    const auto ext = entry.path().extension();
    if (ext != ".hpp" && ext != ".cpp" && ext != ".h") continue;
    ++files;
    std::ifstream in(entry.path());
    std::string line;
    while (std::getline(in, line)) {
      std::smatch m;
      if (!std::regex_search(line, m, include_line)) continue;
      const std::string header = m[2];
      // Our own headers: quoted, and a file that exists inside core/ itself.
      const bool ours =
          m[1] == "\"" &&
          (std::filesystem::exists(entry.path().parent_path() / header) ||
           std::filesystem::exists(std::filesystem::path(SMCSIM_CORE_DIR) / "include" / header));
      EXPECT_TRUE(ours || kAllowedSystemHeaders.count(header) == 1)
          << entry.path() << " includes <" << header << ">";
    }
  }
  EXPECT_GT(files, 10);
}

}  // namespace
