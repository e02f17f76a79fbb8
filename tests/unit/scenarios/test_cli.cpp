// The triax command line (issue 5): exit codes and error messages of check / run / options.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>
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

TEST_CASE("triax run: 24 malformed scenario files exit 2 naming the problem, and write nothing", "[cli][malformed]") {
  struct Bad {
    const char* name;
    std::string text;
    const char* must_contain;
  };
  const std::vector<Bad> cases = {
      {"unknown_key", "[sample]\ndiamter = 0.05\n", "sample.diameter"},
      {"unknown_section", "[samples]\ndiameter = 0.05\n", "samples"},
      {"unknown_top", "nmae = \"x\"\n", "name"},
      {"wrong_type_real", "[sample]\ndiameter = \"wide\"\n", "sample.diameter"},
      {"wrong_type_bool", "[bonds]\nenabled = 1\n", "bonds.enabled"},
      {"wrong_type_int", "[output]\nhistory_every = 1.5\n", "output.history_every"},
      {"negative_size", "[sample]\nheight = -0.1\n", "sample.height"},
      {"zero_size", "[sample]\ndiameter = 0\n", "sample.diameter"},
      {"zero_d_min", "[sample]\nd_min = 0.0\n", "sample.d_min"},
      {"dmin_gt_dmax", "[sample]\nd_min = 0.005\nd_max = 0.004\n", "sample.d_min"},
      {"dmax_too_big", "[sample]\nd_max = 0.02\n", "sample.d_max"},
      {"pressure_zero", "[loading]\nconfining_pressure = 0\n", "loading.confining_pressure"},
      {"pressure_negative", "[loading]\nconfining_pressure = -1e6\n", "loading.confining_pressure"},
      {"nan", "[sample]\nkn = nan\n", "sample.kn"},
      {"inf", "[membrane]\nkn = inf\n", "membrane.kn"},
      {"porosity_one", "[sample]\nporosity = 1.0\n", "sample.porosity"},
      {"damping_one", "[sample]\ndamping = 1.0\n", "sample.damping"},
      {"strain_too_big", "[loading]\ntarget_axial_strain = 0.9\n", "loading.target_axial_strain"},
      {"safety_too_big", "[numerics]\ntimestep_safety = 1.5\n", "numerics.timestep_safety"},
      {"scaling_below_one", "[numerics]\ndensity_scaling = 0.5\n", "numerics.density_scaling"},
      {"bad_convention", "[membrane]\narea_convention = \"outer\"\n", "membrane.area_convention"},
      {"bad_name", "name = \"a b/c\"\n", "name"},
      {"syntax", "[sample\ndiameter = 0.05\n", "syntax"},
      {"binary_garbage", std::string("\x7f\x45\x4c\x46\x02\x01\x01\x00\xff\xfe\x00\x13", 12), "error"},
  };
  REQUIRE(cases.size() >= 20);
  for (const auto& c : cases) {
    INFO(c.name);
    const auto f = write_file(std::string("bad_") + c.name + ".toml", c.text);
    const fs::path out = work_dir() / "never" / c.name;
    const auto r = triax("run '" + f + "' --out '" + out.string() + "' --quiet");
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains(c.must_contain));
    CHECK_FALSE(fs::exists(out));
  }
  const auto e = write_file("empty.toml", "");  // an empty file is the reference scenario (all defaults)
  CHECK(triax("check '" + e + "'").rc == 0);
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
