// The triax command line (issue 5): exit codes and error messages of check / run / options.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>

using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

struct Result {
  int rc = -1;
  std::string out, err;
};

fs::path work_dir() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("triax_cli_test_" + std::to_string(::getpid()));
    fs::create_directories(p);
    return p;
  }();
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string write_file(const std::string& name, const std::string& text) {
  const fs::path p = work_dir() / name;
  std::ofstream(p) << text;
  return p.string();
}

Result triax(const std::string& args) {
  const fs::path out = work_dir() / "stdout.txt", err = work_dir() / "stderr.txt";
  const std::string cmd = std::string("'") + TRIAX_EXE + "' " + args + " >'" + out.string() + "' 2>'" + err.string() +
                          "' </dev/null";
  const int st = std::system(cmd.c_str());
  Result r;
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

}  // namespace

TEST_CASE("triax check: a good file exits 0 and prints the resolved config", "[cli]") {
  const auto f = write_file("good.toml", "name = \"cli_good\"\n[loading]\nconfining_pressure = 4e6\n");
  const auto r = triax("check '" + f + "' --set sample.kn=2e7");
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Contains("name = \"cli_good\"") && Contains("confining_pressure = 4e+06") &&
                        Contains("kn = 2e+07") && Contains("[output]"));
}

TEST_CASE("triax check: a bad file exits 2 naming the key", "[cli]") {
  const auto f = write_file("bad.toml", "[sample]\nd_min = 0.005\n");
  const auto r = triax("check '" + f + "'");
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("sample.d_min = 0.005") && Contains("sample.d_max"));
  const auto g = write_file("good2.toml", "seed = 2\n");
  const auto r2 = triax("check '" + g + "' --set sample.diamter=1");
  CHECK(r2.rc == 2);
  CHECK_THAT(r2.err, Contains("sample.diameter"));
}

TEST_CASE("triax check: missing file exits 2", "[cli]") {
  const auto r = triax("check /nonexistent/scenario.toml");
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("cannot open") && Contains("/nonexistent/scenario.toml"));
}

TEST_CASE("unknown options and subcommands exit 2", "[cli]") {
  auto r = triax("run --bogus");
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("--bogus"));
  r = triax("frobnicate");
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("frobnicate"));
  r = triax("");
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("subcommand"));
  r = triax("check");
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("SCENARIO"));
}

TEST_CASE("triax run: unwritable --out exits 2", "[cli]") {
  const auto r = triax("run --out /proc/triax_no_such_dir/x");
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("--out /proc/triax_no_such_dir/x"));
  const auto f = write_file("plain_file", "x");
  const auto r2 = triax("run --out '" + f + "'");
  CHECK(r2.rc == 2);
  CHECK_THAT(r2.err, Contains("not a directory"));
}

TEST_CASE("triax run: --resume of a nonexistent directory exits 2", "[cli]") {
  const auto r = triax("run --resume /nonexistent/run_dir");
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("--resume /nonexistent/run_dir"));
}

TEST_CASE("triax run: invalid --set and --preset values exit 2 before anything is written", "[cli]") {
  const fs::path out = work_dir() / "new" / "run";
  const auto r2 = triax("run --set loading.confining_pressure=0 --out '" + out.string() + "'");
  CHECK(r2.rc == 2);
  CHECK_THAT(r2.err, Contains("loading.confining_pressure = 0"));
  const auto r3 = triax("run --preset turbo --out '" + out.string() + "'");
  CHECK(r3.rc == 2);
  CHECK_THAT(r3.err, Contains("--preset"));
  const auto r4 = triax("run --set membrane.enabled=false --out '" + out.string() + "' --quiet");
  CHECK(r4.rc == 2);
  CHECK_THAT(r4.err, Contains("membrane.enabled"));
  const auto r5 = triax("run --resume '" + work_dir().string() + "' --preset fast");
  CHECK(r5.rc == 2);
  CHECK_FALSE(fs::exists(work_dir() / "new" / "run" / "history.csv"));
}

TEST_CASE("triax --version and --help exit 0", "[cli]") {
  auto r = triax("--version");
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Contains("triax ") && Contains("git"));
  r = triax("run --help");
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Contains("--resume") && Contains("--set") && Contains("Exit codes"));
  r = triax("--help");
  CHECK(r.rc == 0);
  CHECK_THAT(r.out, Contains("check") && Contains("run") && Contains("demo"));
  fs::remove_all(work_dir());
}
