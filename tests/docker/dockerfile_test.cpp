#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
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

namespace fs = std::filesystem;

// The repository root (the build context), and docker/nginx.Dockerfile and the cluster
// profile's docker/postgres.Dockerfile next to the Dockerfile.
const fs::path kRoot = fs::path(SMCSIM_DOCKERFILE).parent_path().parent_path();
const fs::path kNginxDockerfile = fs::path(SMCSIM_DOCKERFILE).parent_path() / "nginx.Dockerfile";
const fs::path kPostgresDockerfile =
    fs::path(SMCSIM_DOCKERFILE).parent_path() / "postgres.Dockerfile";

const std::vector<Stage>& nginx_stages() {
  static const std::vector<Stage> parsed = parse_stages(kNginxDockerfile.string());
  return parsed;
}

const std::vector<Stage>& postgres_stages() {
  static const std::vector<Stage> parsed = parse_stages(kPostgresDockerfile.string());
  return parsed;
}

std::string read_text(const fs::path& path) {
  std::ifstream in(path);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

// "./core/" -> "core": paths as the build context and .dockerignore name them.
std::string normalized(std::string path) {
  if (path.rfind("./", 0) == 0) path = path.substr(2);
  if (!path.empty() && path[0] == '/') path = path.substr(1);
  while (path.size() > 1 && path.back() == '/') path.pop_back();
  return path;
}

// What the stages COPY or ADD from the build context (COPY --from=<stage> copies none of it).
std::set<std::string> context_sources(const std::vector<Stage>& parsed) {
  std::set<std::string> sources;
  for (const Stage& stage : parsed) {
    for (const std::string& line : stage.lines) {
      std::istringstream words(line);
      std::string keyword, word;
      words >> keyword;
      if (keyword != "COPY" && keyword != "ADD") continue;
      std::vector<std::string> args;
      bool from_stage = false;
      while (words >> word) {
        if (word.rfind("--from", 0) == 0) from_stage = true;
        if (word.rfind("--", 0) != 0) args.push_back(word);
      }
      if (from_stage) continue;
      for (std::size_t i = 0; i + 1 < args.size(); ++i) sources.insert(normalized(args[i]));
    }
  }
  return sources;
}

// The first path component: "docker/nginx.conf" -> "docker".
std::string top_level(const std::string& path) {
  return path.substr(0, path.find('/'));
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

TEST(Dockerfile, NginxAndPostgresImagesAreOnTheSameBase) {
  // One base image for all: `make docker-test` makes it itself when no registry is reachable.
  ASSERT_FALSE(nginx_stages().empty()) << kNginxDockerfile;
  ASSERT_FALSE(postgres_stages().empty()) << kPostgresDockerfile;
  for (const auto* stages : {&nginx_stages(), &postgres_stages()}) {
    for (const Stage& stage : *stages) {
      EXPECT_NE(stage.from.find("debian:bookworm-slim"), std::string::npos) << stage.from;
    }
  }
}

// CMake reads files at configure time (the server compiles schemas/ in): every top-level folder
// the Release build of the smcsim target names must be copied into the build stage.
TEST(Dockerfile, BuildStageCopiesEveryFolderCMakeReads) {
  const std::set<std::string> copied = context_sources(stages());
  ASSERT_TRUE(copied.count("CMakeLists.txt")) << "the build stage does not copy CMakeLists.txt";
  bool tests_off = false;
  for (const std::string& line : stages().front().lines) {
    if (line.find("-DSMCSIM_BUILD_TESTS=OFF") != std::string::npos) tests_off = true;
  }
  ASSERT_TRUE(tests_off) << "the build stage must configure with -DSMCSIM_BUILD_TESTS=OFF";

  std::set<std::string> needed;  // top-level names, with the file that needs each
  std::map<std::string, std::string> needed_by;
  // The root's add_subdirectory() calls, but tests/ (tests, benchmarks and fuzzers are off).
  const std::regex subdirectory(R"(add_subdirectory\(\s*([A-Za-z0-9_.-]+))");
  const std::string root = read_text(kRoot / "CMakeLists.txt");
  for (std::sregex_iterator it(root.begin(), root.end(), subdirectory), end; it != end; ++it) {
    const std::string name = (*it)[1];
    if (name == "tests") continue;
    needed.insert(name);
    needed_by.emplace(name, "CMakeLists.txt");
  }
  // Paths from the source root in every CMake file of the copied folders (and the root's).
  const std::regex from_root(
      R"(\$\{(?:PROJECT_SOURCE_DIR|CMAKE_SOURCE_DIR|smcsim_SOURCE_DIR)\}/([A-Za-z0-9_.-]+))");
  std::vector<fs::path> cmake_files{kRoot / "CMakeLists.txt"};
  for (const std::string& source : copied) {
    const fs::path dir = kRoot / source;
    if (!fs::is_directory(dir)) continue;
    for (const auto& entry : fs::recursive_directory_iterator(dir)) {
      const std::string name = entry.path().filename().string();
      if (name == "CMakeLists.txt" || entry.path().extension() == ".cmake") {
        cmake_files.push_back(entry.path());
      }
    }
  }
  for (const fs::path& file : cmake_files) {
    const std::string text = read_text(file);
    for (std::sregex_iterator it(text.begin(), text.end(), from_root), end; it != end; ++it) {
      const std::string name = (*it)[1];
      needed.insert(name);
      needed_by.emplace(name, fs::relative(file, kRoot).string());
    }
  }
  EXPECT_TRUE(needed.count("schemas")) << "server/CMakeLists.txt no longer reads schemas/?";
  for (const std::string& name : needed) {
    EXPECT_TRUE(fs::exists(kRoot / name)) << name << " (named in " << needed_by[name] << ")";
    EXPECT_TRUE(copied.count(name))
        << needed_by[name] << " reads " << name << "/, which docker/Dockerfile does not COPY";
  }
}

// The contexts are allowlists: `*`, then exactly what the Dockerfile copies, so build/, data/
// and the rest of the tree never reach the engine.
TEST(Dockerfile, DockerignoresSendOnlyWhatTheBuildsCopy) {
  const std::vector<std::pair<fs::path, std::set<std::string>>> files{
      {fs::path(SMCSIM_DOCKERFILE), context_sources(stages())},
      {kNginxDockerfile, context_sources(nginx_stages())},
      {kPostgresDockerfile, context_sources(postgres_stages())}};
  for (const auto& [dockerfile, sources] : files) {
    const fs::path ignore = dockerfile.string() + ".dockerignore";
    std::ifstream in(ignore);
    ASSERT_TRUE(in) << ignore;
    std::vector<std::string> patterns;
    for (std::string line; std::getline(in, line);) {
      line.erase(0, line.find_first_not_of(" \t"));
      line.erase(line.find_last_not_of(" \t\r") + 1);
      if (!line.empty() && line[0] != '#') patterns.push_back(line);
    }
    ASSERT_FALSE(patterns.empty()) << ignore;
    EXPECT_EQ(patterns.front(), "*") << ignore << " must start by leaving everything out";
    std::set<std::string> included;
    for (std::size_t i = 1; i < patterns.size(); ++i) {
      if (patterns[i][0] != '!') continue;
      const std::string path = normalized(patterns[i].substr(1));
      included.insert(path);
      EXPECT_NE(top_level(path), "build") << ignore << ": " << patterns[i];
      EXPECT_NE(top_level(path), "data") << ignore << ": " << patterns[i];
    }
    EXPECT_EQ(included, sources) << ignore << " must let in exactly what " << dockerfile
                                 << " copies from the context";
  }
}

TEST(Dockerfile, EveryInstalledPackageExistsInDebian) {
  // apt-cache reads the package lists that `make test` makes sure are present.
  ASSERT_EQ(run("apt-cache policy").exit_code, 0);
  std::set<std::string> all;
  for (const Stage& stage : stages()) all.insert(stage.packages.begin(), stage.packages.end());
  for (const auto* extra : {&nginx_stages(), &postgres_stages()}) {
    for (const Stage& stage : *extra) all.insert(stage.packages.begin(), stage.packages.end());
  }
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
  // The libraries the binary itself needs (DT_NEEDED) must come from packages the stage
  // lists; what those libraries need in turn (libpq's Kerberos and LDAP, ...) comes with their
  // packages' own Debian dependencies, which apt installs.
  const CommandResult needed = run(std::string("readelf -d '") + SMCSIM_BINARY + "'");
  ASSERT_EQ(needed.exit_code, 0) << needed.output;
  std::set<std::string> direct;
  {
    std::istringstream entries(needed.output);
    std::string entry;
    while (std::getline(entries, entry)) {
      const auto open = entry.find("(NEEDED)");
      const auto lib = entry.find('[');
      if (open != std::string::npos && lib != std::string::npos) {
        direct.insert(entry.substr(lib + 1, entry.find(']', lib) - lib - 1));
      }
    }
  }
  ASSERT_GE(direct.size(), 4U) << needed.output;
  const CommandResult ldd = run(std::string("ldd '") + SMCSIM_BINARY + "'");
  ASSERT_EQ(ldd.exit_code, 0) << ldd.output;
  std::istringstream lines(ldd.output);
  std::string line;
  int checked = 0;
  while (std::getline(lines, line)) {
    const auto arrow = line.find("=> ");
    std::string path;
    if (arrow != std::string::npos) {
      const auto start = line.find_first_not_of(" \t");
      const std::string soname = line.substr(start, line.find(' ', start) - start);
      if (!direct.count(soname)) continue;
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
