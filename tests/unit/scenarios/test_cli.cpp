// The triax command line (issue 5): exit codes and error messages of check / run / options.
#include <catch2/catch.hpp>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

struct Result {
  int rc = -1;
  std::string out, err;
};

/// The binary under test: TRIAX_EXE, or the environment's TRIAX_TEST_EXE (to run these tests against
/// another build, e.g. to see them fail on an older one).
std::string exe() {
  const char* e = std::getenv("TRIAX_TEST_EXE");
  return e && *e ? e : TRIAX_EXE;
}

fs::path work_dir() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("triax_cli_test_" + std::to_string(::getpid()));
    fs::create_directories(p);
    return p;
  }();
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string write_file(const std::string& name, const std::string& text) {
  const fs::path p = work_dir() / name;
  std::ofstream(p) << text;
  return p.string();
}

/// triax under a time limit (a hang fails the test instead of blocking it: exit 124), run in `cwd`
/// (default: here), after the shell commands `prefix` (e.g. a ulimit).
Result triax_limited(const std::string& args, int seconds = 30, const fs::path& cwd = {},
                     const std::string& prefix = "") {
  const fs::path out = work_dir() / "stdout.txt", err = work_dir() / "stderr.txt";
  const std::string cmd = (cwd.empty() ? std::string() : "cd '" + cwd.string() + "' && ") + prefix + "timeout -k 5 " +
                          std::to_string(seconds) + " '" + exe() + "' " + args + " >'" + out.string() + "' 2>'" +
                          err.string() + "' </dev/null";
  const int st = std::system(cmd.c_str());
  Result r;
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.out = slurp(out);
  r.err = slurp(err);
  return r;
}

/// Every regular file under `dir` with its bytes (the directory's contents, to compare before and after).
std::map<std::string, std::string> contents(const fs::path& dir) {
  std::map<std::string, std::string> m;
  if (!fs::exists(dir)) return m;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    m[fs::relative(e.path(), dir).string() + (e.is_directory() ? "/" : "")] =
        e.is_regular_file() ? slurp(e.path()) : "";
  return m;
}

Result triax(const std::string& args) {
  const fs::path out = work_dir() / "stdout.txt", err = work_dir() / "stderr.txt";
  const std::string cmd = "'" + exe() + "' " + args + " >'" + out.string() + "' 2>'" + err.string() + "' </dev/null";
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

TEST_CASE("triax check --preset: fast and medium scale the density and shorten the step-counted ramps by its root",
          "[cli]") {
  // The physical durations of the ramps stay the reference's: steps x sqrt(density scaling) = 100,000
  // (shear ramp) and 50,000 (confinement ramp), the hold cap 200,000; --set still applies after.
  const std::string e = (work_dir() / "empty_preset.toml").string();
  std::ofstream(e) << "";
  struct Case {
    const char* preset;
    const char* density;
    const char* ramp;
    const char* confine_ramp;
    const char* hold;
  };
  for (const Case c : {Case{"reference", "density_scaling = 1.0", "ramp_steps = 100000", "confine_ramp_steps = 50000",
                            "max_hold_steps = 200000"},
                       Case{"fast", "density_scaling = 100.0", "ramp_steps = 10000", "confine_ramp_steps = 5000",
                            "max_hold_steps = 20000"},
                       Case{"medium", "density_scaling = 10.0", "ramp_steps = 31623", "confine_ramp_steps = 15811",
                            "max_hold_steps = 63246"}}) {
    INFO("--preset " << c.preset);
    const auto r = triax(std::string("check '") + e + "' --preset " + c.preset);
    REQUIRE(r.rc == 0);
    CHECK_THAT(r.out, Contains(c.density) && Contains(c.ramp) && Contains(c.confine_ramp) && Contains(c.hold));
  }
  const auto r = triax("check '" + e + "' --preset medium --set numerics.density_scaling=3");
  CHECK_THAT(r.out, Contains("density_scaling = 3.0"));
}

// ---- issue 16: bad input refused up front, before anything is written; no crash, no hang ----------

TEST_CASE("issue 16: absurd, denormal and infeasible settings exit 2 in check and run, naming the keys",
          "[cli][issue16]") {
  struct Bad {
    const char* name;  // the case
    std::string sets;
    std::vector<std::string> must_contain;
    std::string must_not_contain;
  };
  const std::vector<Bad> cases = {
      // 5: 200 spheres in a 30 mm high sample fill 4 mm of it
      {"5_height_mismatch",
       "--set sample.n_particles=200 --set sample.height=0.03",
       {"sample.n_particles", "sample.height", "10 %"},
       ""},
      {"5_height_mismatch_4000",
       "--set sample.n_particles=4000 --set sample.height=0.03",
       {"sample.n_particles", "sample.height"},
       ""},
      // 7: std::length_error one step into confinement
      {"7_pressure_1e12", "--set loading.confining_pressure=1e12", {"loading.confining_pressure", "<= 1e+09"}, ""},
      {"7_pressure_1e308", "--set loading.confining_pressure=1e308", {"loading.confining_pressure"}, ""},
      // 10: N from the porosity without the 1e8 cap; a membrane of 1e9 balls
      {"10_n_from_porosity",
       "--set sample.n_particles=0 --set sample.d_min=1e-5 --set sample.d_max=1e-5",
       {"sample.n_particles", "sample.porosity", "1e8"},
       ""},
      {"10_membrane_ratio", "--set membrane.diameter_ratio=1e-3", {"membrane.diameter_ratio", "1e8"}, ""},
      // 11: the lattice loop never ends
      {"11_diameter_1e308", "--set sample.diameter=1e308 --set sample.height=1e308", {"sample.diameter", "<= 10"}, ""},
      // 12: the Membrane constructor never ends
      {"12_d_min_denormal", "--set sample.d_min=5e-324", {"sample.d_min", "denormal"}, ""},
      // 21: passes check, then "dt = 0 is invalid" naming no key
      {"21_density_denormal", "--set sample.density=4.9e-324", {"sample.density", "denormal"}, ""},
      {"21_density_tiny", "--set sample.density=1e-300", {"sample.density", ">= 1"}, ""},
      // 22: a section given as a key was answered with "did you mean sample.damping?"
      {"22_section_as_key",
       "--set loading=4e6",
       {"loading is a section", "loading.confining_pressure"},
       "sample.damping"},
  };
  const auto empty = write_file("i16_empty.toml", "");
  for (const auto& c : cases) {
    INFO(c.name);
    const auto r = triax_limited("check '" + empty + "' " + c.sets, 20);
    INFO(r.err);
    CHECK(r.rc == 2);
    for (const auto& m : c.must_contain) CHECK_THAT(r.err, Contains(m));
    if (!c.must_not_contain.empty()) CHECK_THAT(r.err, !Contains(c.must_not_contain));
    const fs::path out = work_dir() / "i16_never" / c.name;
    const auto r2 = triax_limited("run '" + empty + "' " + c.sets + " --out '" + out.string() + "' --quiet", 20);
    INFO(r2.err);
    CHECK(r2.rc == 2);
    CHECK_THAT(r2.err, Contains(c.must_contain.front()));
    CHECK_FALSE(fs::exists(out));
  }
}

TEST_CASE("issue 16 case 13: triax check prints the derived sizes, memory and time per step", "[cli][issue16]") {
  const auto empty = write_file("i16_empty.toml", "");
  // 3.7 million spheres of 1-2 mm in a 0.2 x 0.4 m sample (N from the porosity)
  const auto r = triax_limited("check '" + empty +
                                   "' --set sample.n_particles=0 --set sample.diameter=0.2 "
                                   "--set sample.height=0.4 --set sample.d_min=0.001 --set sample.d_max=0.002",
                               20);
  INFO(r.err);
  CHECK(r.rc == 0);
  CHECK_THAT(r.err, Contains("sample spheres (from the porosity)") && Contains("membrane") && Contains("memory ~") &&
                        Contains("ms per step") && Contains("generation <="));
  const auto r2 = triax_limited("check '" + empty + "'", 20);  // the reference scene: 7250 spheres, 121 balls a ring
  CHECK(r2.rc == 0);
  CHECK_THAT(r2.err, Contains("7250 sample spheres") && Contains(" x 121 = "));
}

TEST_CASE("issue 16 cases 6, 19: --out \"\", ., .., the current directory and name=.. are refused", "[cli][issue16]") {
  const fs::path cwd = work_dir() / "i16_cwd";
  fs::create_directories(cwd);
  const auto empty = write_file("i16_empty.toml", "");
  const std::vector<std::string> outs = {
      "--out ''",      "--out .",      "--out ..",     "--out ./", "--out '" + cwd.string() + "'",
      "--set name=..", "--set name=.", "--out out/..", "--out /"};
  for (const std::string& out : outs) {
    INFO(out);
    const auto r = triax_limited("run '" + empty + "' " + out + " --quiet", 20, cwd);
    INFO(r.err);
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("--out") || Contains("name"));
    CHECK(fs::is_empty(cwd));  // nothing written here (or in out/)
  }
}

TEST_CASE("issue 16 cases 9, 15: only regular files are read (a FIFO, /dev/zero, a directory)", "[cli][issue16]") {
  // 15: `mkfifo f; triax check f` blocked forever
  const fs::path fifo = work_dir() / "i16_fifo.toml";
  fs::remove(fifo);
  REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
  auto r = triax_limited("check '" + fifo.string() + "'", 10);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("not a regular file") && Contains(fifo.string()));
  r = triax_limited("run '" + fifo.string() + "' --out '" + (work_dir() / "i16_fifo_out").string() + "'", 10);
  CHECK(r.rc == 2);
  CHECK_FALSE(fs::exists(work_dir() / "i16_fifo_out"));
  // 9: sample.file=/dev/zero (and state.bin a symbolic link to it) was read without end, then bad_alloc;
  // the memory limit makes the old behaviour fail fast instead of eating the machine's memory (not
  // under a sanitizer, whose shadow memory needs far more address space)
  const std::string limit = std::string(TRIAX_SANITIZER) == "none" ? "ulimit -v 4000000; " : "";
  const auto empty = write_file("i16_empty.toml", "");
  const fs::path out = work_dir() / "i16_zero_out";
  r = triax_limited("run '" + empty + "' --set sample.file=/dev/zero --out '" + out.string() + "' --quiet", 20, {},
                    limit);
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("sample.file") && Contains("/dev/zero") && Contains("not a regular file"));
  CHECK_FALSE(fs::exists(out));
  const fs::path run = work_dir() / "i16_zero_run";
  fs::create_directories(run / "checkpoint");
  REQUIRE(triax_limited("check '" + empty + "'", 20).rc == 0);
  fs::copy_file(work_dir() / "stdout.txt", run / "config.toml");  // the resolved reference scenario
  std::ofstream(run / "history.csv") << "step,time\n1,2\n";
  fs::create_symlink("/dev/zero", run / "checkpoint/state.bin");
  const auto before = contents(run);
  r = triax_limited("run --resume '" + run.string() + "' --quiet", 20, {}, limit);
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("state.bin") && Contains("not a regular file"));
  CHECK(contents(run) == before);
  // 22: a sample.file that is a directory said "truncated (0 bytes)"
  const fs::path dir = work_dir() / "i16_sample_dir";
  fs::create_directories(dir);
  r = triax_limited("run '" + empty + "' --set 'sample.file=" + dir.string() + "' --out '" + out.string() + "' --quiet",
                    20);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains(dir.string()) && Contains("is a directory"));
  CHECK_THAT(r.err, !Contains("truncated"));
  CHECK_FALSE(fs::exists(out));
}

TEST_CASE("issue 16 case 17: a bad saved sample leaves nothing behind", "[cli][issue16]") {
  const auto empty = write_file("i16_empty.toml", "");
  std::string random(4096, '\0');
  for (std::size_t k = 0; k < random.size(); ++k) random[k] = static_cast<char>((k * 2654435761u) >> 13);
  std::string header("TRXSAMP1\x01\x00\x00\x00\x00\x00\x00\x00", 16);
  header += std::string("\xff\x00\x00\x00\x00\x00\x00\x00", 8) + std::string(8, '\0') + "short";
  const std::vector<std::pair<std::string, std::string>> samples = {
      {"empty", ""}, {"random", random}, {"header_only", header}};
  for (const auto& [name, bytes] : samples) {
    INFO(name);
    const fs::path f = work_dir() / ("i16_sample_" + name + ".bin");
    std::ofstream(f, std::ios::binary | std::ios::trunc) << bytes;
    const fs::path out = work_dir() / ("i16_bad_sample_" + name);
    const auto r = triax_limited(
        "run '" + empty + "' --set 'sample.file=" + f.string() + "' --out '" + out.string() + "' --quiet", 20);
    INFO(r.err);
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("sample.file"));
    CHECK_FALSE(fs::exists(out));  // no config.toml, no header-only history.csv, no empty folders
    CHECK(slurp(f) == bytes);
  }
}

TEST_CASE("issue 16 case 8: a file named checkpoint or a directory named config.toml in --out is refused",
          "[cli][issue16]") {
  const auto empty = write_file("i16_empty.toml", "");
  const fs::path a = work_dir() / "i16_in_the_way_a", b = work_dir() / "i16_in_the_way_b";
  fs::create_directories(a);
  std::ofstream(a / "checkpoint") << "not a folder";
  fs::create_directories(b / "config.toml");
  for (const fs::path& d : {a, b}) {
    for (const char* extra : {"", " --overwrite"}) {
      INFO(d.string() << extra);
      const auto before = contents(d);
      const auto r = triax_limited("run '" + empty + "' --out '" + d.string() + "' --quiet" + extra, 20);
      INFO(r.err);
      CHECK(r.rc == 2);  // not an uncaught filesystem_error (134)
      CHECK_THAT(r.err, Contains("in the way") && Contains(d.string()));
      CHECK(contents(d) == before);
    }
  }
}

TEST_CASE("issue 16 case 22: control characters (NUL) in values do not cut the message", "[cli][issue16]") {
  const auto f = write_file("i16_nul.toml", "name = \"a\\u0000b-tail\"\n");
  auto r = triax_limited("check '" + f + "'", 20);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("b-tail") && Contains("\\u0000") && Contains("name"));
  const auto g = write_file("i16_nul2.toml", "[sample]\nfile = \"x\\u0000y-tail\"\n");
  r = triax_limited("check '" + g + "'", 20);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("y-tail") && Contains("sample.file"));
}

TEST_CASE("triax keys prints scenarios/reference.toml, which triax check accepts", "[cli]") {
  const auto r = triax("keys");
  CHECK(r.rc == 0);
  CHECK(r.out == slurp(TRIAX_REFERENCE_TOML));
  const auto c = triax("check '" + write_file("keys.toml", r.out) + "'");
  CHECK(c.rc == 0);
  CHECK_THAT(c.err, Contains("is valid"));
}

TEST_CASE("triax check and run note a key that the scenario makes inert (valid input, exit 0)", "[cli]") {
  const auto empty = write_file("inert_empty.toml", "");
  const auto r = triax_limited(
      "check '" + empty + "' --set membrane.interrow_bonds=linear --set membrane.interrow_shear_ratio=0.3", 20);
  INFO(r.err);
  CHECK(r.rc == 0);
  CHECK_THAT(r.err, Contains("triax check: note: membrane.interrow_shear_ratio = 0.3 has no effect unless "
                             "membrane.interrow_bonds = \"latex\""));
  const auto r2 = triax_limited("check '" + empty + "'", 20);
  CHECK(r2.rc == 0);
  CHECK_THAT(r2.err, !Contains("note:"));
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
  CHECK_THAT(r.out, Contains("check") && Contains("run") && Contains("keys") && Contains("demo"));
  fs::remove_all(work_dir());
}
