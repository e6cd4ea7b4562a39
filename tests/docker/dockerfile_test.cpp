#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

struct Stage {
  std::string from;                // the FROM line
  std::vector<std::string> lines;  // instructions, continuation lines joined
  std::set<std::string> packages;  // apt-get install arguments
};

struct CommandResult {
  int exit_code;
  std::string output;
};

CommandResult run(const std::string& command) {
  CommandResult result{-1, ""};
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return result;
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, pipe)) > 0) result.output.append(buffer, n);
  const int status = pclose(pipe);
  result.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return result;
}

std::vector<std::string> instructions(const std::string& path) {
  std::ifstream in(path);
  std::vector<std::string> out;
  std::string line, current;
  while (std::getline(in, line)) {
    const auto first = line.find_first_not_of(" \t");
    if (current.empty() && (first == std::string::npos || line[first] == '#')) continue;
    const bool continued = !line.empty() && line.back() == '\\';
    current += continued ? line.substr(0, line.size() - 1) + " " : line;
    if (!continued) {
      out.push_back(current);
      current.clear();
    }
  }
  if (!current.empty()) out.push_back(current);
  return out;
}

std::vector<Stage> parse_stages(const std::string& path) {
  std::vector<Stage> stages;
  for (const std::string& instruction : instructions(path)) {
    std::istringstream words(instruction);
    std::string keyword;
    words >> keyword;
    if (keyword == "FROM") {
      stages.push_back(Stage{instruction, {}, {}});
      continue;
    }
    if (stages.empty()) continue;
    stages.back().lines.push_back(instruction);
    if (keyword != "RUN") continue;
    // Packages are the non-option words after "apt-get install", up to the next shell operator.
    std::string word, prev;
    bool in_install = false;
    while (words >> word) {
      if (word == "&&" || word == ";" || word == "||" || word == "|")
        in_install = false;
      else if (prev == "apt-get" && word == "install")
        in_install = true;
      else if (in_install && word[0] != '-')
        stages.back().packages.insert(word);
      prev = word;
    }
  }
  return stages;
}

const std::vector<Stage>& stages() {
  static const std::vector<Stage> parsed = parse_stages(SMCSIM_DOCKERFILE);
  return parsed;
}

const Stage& runtime_stage() {
  return stages().back();
}

bool has_instruction(const Stage& stage, const std::string& prefix) {
  for (const std::string& line : stage.lines) {
    if (line.rfind(prefix, 0) == 0) return true;
  }
  return false;
}

// The package that owns a file, trying the merged-/usr twin and the resolved path, since dpkg
// records files under the path the package shipped them at.
std::string owner_of(const std::string& path) {
  std::vector<std::string> candidates{path};
  if (path.rfind("/usr/", 0) == 0)
    candidates.push_back(path.substr(4));
  else
    candidates.push_back("/usr" + path);
  std::error_code ec;
  const std::string real = std::filesystem::canonical(path, ec).string();
  if (!ec && real != path) {
    candidates.push_back(real);
    if (real.rfind("/usr/", 0) == 0) candidates.push_back(real.substr(4));
  }
  for (const std::string& candidate : candidates) {
    const CommandResult r = run("dpkg -S '" + candidate + "'");
    if (r.exit_code != 0) continue;
    std::string package = r.output.substr(0, r.output.find(':'));
    if (package.find(',') == std::string::npos) return package;
  }
  return "";
}

TEST(Dockerfile, IsMultiStageOnBookwormSlim) {
  ASSERT_GE(stages().size(), 2u);
  for (const Stage& stage : stages()) {
    EXPECT_NE(stage.from.find("debian:bookworm-slim"), std::string::npos) << stage.from;
  }
  EXPECT_FALSE(runtime_stage().packages.empty());
}

TEST(Dockerfile, RuntimeStageRunsAsNonRootWithVolumePortSignalAndHealthcheck) {
  const Stage& stage = runtime_stage();
  EXPECT_TRUE(has_instruction(stage, "USER smcsim"));
  EXPECT_TRUE(has_instruction(stage, "VOLUME /data"));
  EXPECT_TRUE(has_instruction(stage, "EXPOSE 8080"));
  EXPECT_TRUE(has_instruction(stage, "STOPSIGNAL SIGTERM"));
  EXPECT_TRUE(has_instruction(stage, "HEALTHCHECK"));
  for (const std::string& package : stage.packages) {
    EXPECT_EQ(package.find("-dev"), std::string::npos) << package << " in the runtime stage";
  }
}

TEST(Dockerfile, EveryInstalledPackageExistsInDebian) {
  // apt-cache reads the package lists that `make test` makes sure are present.
  ASSERT_EQ(run("apt-cache policy").exit_code, 0);
  std::set<std::string> all;
  for (const Stage& stage : stages()) all.insert(stage.packages.begin(), stage.packages.end());
  std::string command = "apt-cache show --no-all-versions";
  for (const std::string& package : all) command += " '" + package + "'";
  const CommandResult r = run(command);  // one call: apt-cache loads its cache once
  for (const std::string& package : all) {
    EXPECT_NE(r.output.find("Package: " + package + "\n"), std::string::npos)
        << package << " is not a Debian 12 package: " << r.output.substr(0, 500);
  }
  EXPECT_EQ(r.exit_code, 0) << r.output.substr(0, 2000);
}

TEST(Dockerfile, RuntimeStageProvidesEverySharedLibraryOfTheBinary) {
  const CommandResult ldd = run(std::string("ldd '") + SMCSIM_BINARY + "'");
  ASSERT_EQ(ldd.exit_code, 0) << ldd.output;
  std::istringstream lines(ldd.output);
  std::string line;
  int checked = 0;
  while (std::getline(lines, line)) {
    const auto arrow = line.find("=> ");
    std::string path;
    if (arrow != std::string::npos) {
      path = line.substr(arrow + 3, line.find(" (", arrow) - arrow - 3);
    } else if (line.find_first_not_of(" \t") != std::string::npos &&
               line[line.find_first_not_of(" \t")] == '/') {
      const auto start = line.find_first_not_of(" \t");
      path = line.substr(start, line.find(" (") - start);  // the dynamic loader
    }
    if (path.empty()) continue;
    ASSERT_NE(path, "not found") << line;
    const std::string name = std::filesystem::path(path).filename().string();
    // Sanitizer runtimes are linked only in `make test` builds, never in the image's Release one.
    if (name.rfind("libasan", 0) == 0 || name.rfind("libubsan", 0) == 0 ||
        name.rfind("libtsan", 0) == 0 || name.rfind("liblsan", 0) == 0) {
      continue;
    }
    const std::string owner = owner_of(path);
    ASSERT_FALSE(owner.empty()) << path << " belongs to no Debian package";
    EXPECT_TRUE(runtime_stage().packages.count(owner))
        << path << " comes from " << owner << ", which the runtime stage does not install";
    ++checked;
  }
  EXPECT_GE(checked, 4);  // at least libc, libstdc++, sqlite and httplib were seen
}

}  // namespace
