// Issue 16, "Never lose a result, never crash, never hang": `triax run` against a finished run, two
// processes on one directory, forged checkpoints, full disks and file size limits, on the smallest
// scene (385 spheres of 1.5-2.4 mm in a 12 x 24 mm sample, 1,435 membrane balls, 0.2 % axial strain:
// ~0.5 s a run from the shared sample). The sample is generated once, by the reference run.
// Every triax call has a time limit, so that a hang (the old behaviour of some cases) fails the test.
#include <catch2/catch.hpp>
#include <sys/wait.h>
#include <unistd.h>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <string_view>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include "dem/core/archive.hpp"

using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

// Checkpoints at the stage ends only: after the membrane (1), at the start of the shear (2, no hold),
// at the end (3). The lattice generation of before docs/model.md D16: in 5,000 consolidation steps the
// mixed one packs this tiny sample to porosity 0.565, 21 % too tall (refused); these tests are about
// files and exit codes, and the lattice settles fast enough.
constexpr const char* kScenario = R"(name = "tiny"
seed = 3
[sample]
diameter = 0.012
height = 0.024
n_particles = 0
porosity = 0.47
d_min = 0.0015
d_max = 0.0024
max_consolidation_steps = 5000
start_size = 0.7
jitter = "xy"
mixing_steps = 0
[loading]
confining_pressure = 1e6
target_axial_strain = 0.002
confine_ramp_steps = 300
max_hold_steps = 0
ramp_steps = 100
[numerics]
density_scaling = 100
[output]
history_every = 50
snapshot_every_strain = 0.001
checkpoint_every_seconds = 0
)";

/// The binary under test: TRIAX_EXE, or the environment's TRIAX_TEST_EXE (another build).
std::string exe() {
  const char* e = std::getenv("TRIAX_TEST_EXE");
  return e && *e ? e : TRIAX_EXE;
}

/// The tests' folder, removed at exit (several runs with snapshots) unless TRIAX_KEEP_TEST_DIR is set.
fs::path work_dir() {
  struct Dir {
    fs::path p;
    ~Dir() {
      std::error_code ec;
      if (!std::getenv("TRIAX_KEEP_TEST_DIR")) fs::remove_all(p, ec);
    }
  };
  static const Dir d = [] {
    fs::path p = fs::temp_directory_path() / ("triax_safety_" + std::to_string(::getpid()));
    fs::remove_all(p);
    fs::create_directories(p);
    return Dir{p};
  }();
  return d.p;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

std::string scenario() {
  static const std::string p = [] {
    const fs::path f = work_dir() / "tiny.toml";
    std::ofstream(f) << kScenario;
    return f.string();
  }();
  return p;
}

std::string q(const fs::path& p) { return "'" + p.string() + "'"; }

/// The shared sample, made by the reference run.
const fs::path& sample_path() {
  static const fs::path p = work_dir() / "sample.bin";
  return p;
}
std::string sf() { return "--set 'sample.file=" + sample_path().string() + "'"; }

/// The fault library's settings for the shell (tests/support/faultfs.cpp).
std::string fault(const std::string& path, int from = 1) {
  return "ASAN_OPTIONS=\"${ASAN_OPTIONS:+$ASAN_OPTIONS:}verify_asan_link_order=0\" LD_PRELOAD='" +
         std::string(TRIAX_FAULTFS) + "' TRIAX_FAULT_PATH='" + path + "' TRIAX_FAULT_FROM=" + std::to_string(from) +
         " ";
}

struct Result {
  int rc = -1;
  std::string err;
};

/// The wall-time limits below are for an optimised build; a sanitizer build runs 50-300 x slower
/// (ASan, measured), so its limits are 20 x longer (they catch a hang, not a slow run).
constexpr int kTimeScale = std::string_view(TRIAX_SANITIZER) == "none" ? 1 : 20;

std::string command(const std::string& args, const fs::path& err, const std::string& prefix, int seconds) {
  return prefix + "timeout -k 5 " + std::to_string(kTimeScale * seconds) + " '" + exe() + "' " + args + " 2>" + q(err) +
         " </dev/null";
}

/// triax in the foreground, after `prefix` (shell: a ulimit, environment variables).
Result triax(const std::string& args, const std::string& prefix = "", int seconds = 120) {
  const fs::path err = work_dir() / "stderr.txt";
  const int st = std::system(("{ " + command(args, err, prefix, seconds) + "; }").c_str());
  Result r;
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.err = slurp(err);
  return r;
}

/// triax in the background, its stderr in `err`.
struct Background {
  pid_t pid = -1;
  fs::path err;
  int status = -1;
  bool ended = false;
};
Background start(const std::string& args, const fs::path& err) {
  Background b;
  b.err = err;
  const std::string cmd = "exec '" + exe() + "' " + args + " 2>" + q(err) + " </dev/null";
  b.pid = ::fork();
  if (b.pid == 0) {
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return b;
}
/// Waits until the process has written `text` to stderr (true), or has ended, or `seconds` passed.
bool wait_for(Background& b, const std::string& text, double seconds) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < kTimeScale * seconds) {
    if (slurp(b.err).find(text) != std::string::npos) return true;
    if (!b.ended && ::waitpid(b.pid, &b.status, WNOHANG) == b.pid) b.ended = true;
    if (b.ended) return slurp(b.err).find(text) != std::string::npos;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return false;
}
/// Sends `sig` (unless it has ended) and returns the exit code, or -signal.
int stop(Background& b, int sig) {
  if (!b.ended) {
    ::kill(b.pid, sig);
    ::waitpid(b.pid, &b.status, 0);
    b.ended = true;
  }
  return WIFEXITED(b.status) ? WEXITSTATUS(b.status) : -WTERMSIG(b.status);
}

/// Every entry under `dir` with the bytes of the regular files: the directory, to compare.
std::map<std::string, std::string> contents(const fs::path& dir) {
  std::map<std::string, std::string> m;
  if (!fs::exists(dir)) return m;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    m[fs::relative(e.path(), dir).string() + (e.is_directory() ? "/" : "")] =
        e.is_regular_file() ? slurp(e.path()) : "";
  return m;
}

/// Temporary files (NAME.tmp.PID) left anywhere under `dir`.
int temporaries(const fs::path& dir) {
  int n = 0;
  if (fs::exists(dir))
    for (const auto& e : fs::recursive_directory_iterator(dir))
      if (e.path().filename().string().find(".tmp.") != std::string::npos) ++n;
  return n;
}

fs::path copy_of(const fs::path& src, const std::string& name) {
  const fs::path d = work_dir() / name;
  fs::remove_all(d);
  fs::copy(src, d, fs::copy_options::recursive);
  return d;
}

/// The finished reference run (it generates the shared sample).
const fs::path& reference_run() {
  static const fs::path dir = [] {
    const fs::path d = work_dir() / "ref";
    const auto r = triax("run '" + scenario() + "' --out " + q(d) + " --quiet --no-plots " + sf());
    INFO(r.err);
    REQUIRE(r.rc == 0);
    REQUIRE(fs::exists(sample_path()));
    return d;
  }();
  return dir;
}

// --- a checkpoint, forged: the payload edited and its checksum recomputed -------------------------

std::uint64_t fnv1a64(std::string_view bytes) {
  std::uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

/// A checkpoint file and where the values of its "run" section's fields sit in it (found by name with
/// core::list_fields: a 32-byte header, then the payload's sections of named, typed fields).
struct Checkpoint {
  fs::path path;
  std::string bytes;
  std::map<std::string, dem::core::FieldInfo> run;  // the "run" section's fields by name
  template <class T> std::size_t at(const std::string& field) const {
    const auto it = run.find(field);
    REQUIRE(it != run.end());
    REQUIRE(it->second.size == sizeof(T));
    return 32 + static_cast<std::size_t>(it->second.offset);
  }
  template <class T> T get(const std::string& field) const {
    T v;
    std::memcpy(&v, bytes.data() + at<T>(field), sizeof v);
    return v;
  }
  template <class T> void set(const std::string& field, T v) { std::memcpy(bytes.data() + at<T>(field), &v, sizeof v); }
  void save() {
    const std::uint64_t h = fnv1a64(std::string_view(bytes).substr(32));
    std::memcpy(bytes.data() + 24, &h, sizeof h);
    std::ofstream(path, std::ios::binary | std::ios::trunc) << bytes;
  }
};
Checkpoint open_checkpoint(const fs::path& p) {
  Checkpoint c{p, slurp(p), {}};
  REQUIRE(c.bytes.size() > 64);
  for (const dem::core::FieldInfo& f : dem::core::list_fields(std::string_view(c.bytes).substr(32), p.string()))
    if (f.section == "run") c.run[f.name] = f;
  REQUIRE(c.run.count("state.stage"));
  return c;
}

}  // namespace

TEST_CASE("issue 16 cases 1, 3, 17: a directory holding a run is refused before anything is touched",
          "[safety][issue16]") {
  const fs::path d = copy_of(reference_run(), "c1");
  const auto before = contents(d);
  // 1: another seed with the saved sample: the sample settings differ. The old code truncated
  // history.csv and replaced config.toml first, and the result was lost.
  for (const char* extra : {"", " --overwrite"}) {
    INFO(extra);
    const auto r =
        triax("run '" + scenario() + "' --set seed=8 " + sf() + " --out " + q(d) + " --quiet --no-plots" + extra);
    INFO(r.err);
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("other sample settings"));
    CHECK(contents(d) == before);
  }
  // 17: into a new directory, the same error leaves nothing behind
  const fs::path fresh = work_dir() / "c1_fresh";
  auto r = triax("run '" + scenario() + "' --set seed=8 " + sf() + " --out " + q(fresh) + " --quiet --no-plots");
  CHECK(r.rc == 2);
  CHECK_FALSE(fs::exists(fresh));
  // 3: other settings (the right sample): the old result was silently overwritten
  r = triax("run '" + scenario() + "' --set loading.confining_pressure=2e6 " + sf() + " --out " + q(d) +
            " --quiet --no-plots");
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("holds a previous run") && Contains("--overwrite") && Contains("--resume"));
  CHECK(contents(d) == before);
}

TEST_CASE("issue 16 case 3: --overwrite replaces a run only once the new one has its first checkpoint",
          "[safety][issue16]") {
  const fs::path d = copy_of(reference_run(), "c3");
  const auto before = contents(d);
  const std::string args = "run '" + scenario() + "' --set loading.confining_pressure=2e6 " + sf() + " --out " + q(d) +
                           " --overwrite --quiet --no-plots";
  // The new run fails before its first checkpoint (it is larger than the file size limit): the old
  // run is put back as it was.
  auto r = triax(args, "ulimit -f 1024; ");
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("state.bin") && Contains("File too large"));
  CHECK(contents(d) == before);
  // It succeeds: the new run replaces the old one, and nothing of the old one is left.
  r = triax(args);
  INFO(r.err);
  CHECK(r.rc == 0);
  CHECK_THAT(slurp(d / "summary.json"), Contains("\"confining_pressure\": 2000000,"));
  CHECK_THAT(slurp(d / "config.toml"), Contains("confining_pressure = 2e+06"));
  CHECK_FALSE(fs::exists(d / ".previous"));
  CHECK_FALSE(fs::exists(d / ".triax.lock"));
  CHECK_FALSE(fs::exists(d / "sample.bin"));  // the old run's (this one read the shared sample)
  // While a new run is under way, the old run's summary.json no longer sits beside the new config.
  const fs::path e = copy_of(reference_run(), "c3_during");
  Background b = start("run '" + scenario() +
                           "' --set loading.confining_pressure=2e6 --set "
                           "loading.target_axial_strain=0.3 " +
                           sf() + " --out " + q(e) + " --overwrite --no-plots",
                       work_dir() / "c3_during.txt");
  REQUIRE(wait_for(b, "[shear] start", 60));
  CHECK_FALSE(fs::exists(e / "summary.json"));
  CHECK_FALSE(fs::exists(e / ".previous"));  // deleted at the first checkpoint
  CHECK_THAT(slurp(e / "config.toml"), Contains("confining_pressure = 2e+06"));
  CHECK(stop(b, SIGINT) == 130);
}

TEST_CASE("issue 16 cases 2, 20: --resume of a finished run, or without a checkpoint, exits 2 and changes nothing",
          "[safety][issue16]") {
  const fs::path d = copy_of(reference_run(), "c20");
  const auto before = contents(d);
  auto r = triax("run --resume " + q(d) + " --quiet --no-plots");
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("finished"));
  CHECK(contents(d) == before);  // summary.json not rewritten (its timing was zeroed)
  fs::remove(d / "checkpoint/state.bin");
  const auto before2 = contents(d);
  r = triax("run --resume " + q(d) + " --quiet --no-plots");  // restarted from scratch, truncating history.csv
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("no checkpoint"));
  CHECK(contents(d) == before2);
}

TEST_CASE("issue 16 case 4: a lock keeps a second run or resume off a directory in use; a stale lock is replaced",
          "[safety][issue16]") {
  reference_run();
  const fs::path d = work_dir() / "c4";
  Background first =
      start("run '" + scenario() + "' " + sf() + " --set loading.target_axial_strain=0.3 --out " + q(d) + " --no-plots",
            work_dir() / "c4_first.txt");
  REQUIRE(wait_for(first, "[shear] start", 60));
  auto r = triax("run --resume " + q(d) + " --quiet --no-plots", "", 30);
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("in use by triax process " + std::to_string(first.pid)));
  r = triax("run '" + scenario() + "' " + sf() + " --out " + q(d) + " --overwrite --quiet --no-plots", "", 30);
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("in use by triax process"));
  CHECK(stop(first, SIGKILL) == -SIGKILL);
  REQUIRE(fs::exists(d / ".triax.lock"));  // left by the killed process: stale
  Background second = start("run --resume " + q(d) + " --no-plots", work_dir() / "c4_second.txt");
  REQUIRE(wait_for(second, "[resume]", 60));
  CHECK_THAT(slurp(second.err), Contains("stale lock of process " + std::to_string(first.pid)));
  r = triax("run --resume " + q(d) + " --quiet --no-plots", "", 30);  // two resumes at once
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("in use by triax process " + std::to_string(second.pid)));
  CHECK(stop(second, SIGINT) == 130);
  CHECK_FALSE(fs::exists(d / ".triax.lock"));
}

TEST_CASE("issue 16 case 16: a forged checkpoint (checksum recomputed) is refused, nothing changed",
          "[safety][issue16]") {
  reference_run();
  // A checkpoint in the shear: interrupted right after the shear started.
  const fs::path mid = work_dir() / "c16";
  Background b = start(
      "run '" + scenario() + "' " + sf() + " --set loading.target_axial_strain=0.3 --out " + q(mid) + " --no-plots",
      work_dir() / "c16_run.txt");
  REQUIRE(wait_for(b, "[shear] start", 60));
  REQUIRE(stop(b, SIGINT) == 130);
  {
    const Checkpoint c = open_checkpoint(mid / "checkpoint/state.bin");  // the layout this test assumes:
    REQUIRE(c.get<std::int32_t>("state.stage") == 3);                    // stage shear
    REQUIRE(c.get<std::uint64_t>("state.history_bytes") == fs::file_size(mid / "history.csv"));
    const std::string js = slurp(mid / "summary.json");
    const auto k = js.find("\"dt_shear\": ");
    REQUIRE(k != std::string::npos);
    REQUIRE(c.get<double>("state.dt_shear") == std::stod(js.substr(k + 12)));
  }
  struct Forgery {
    const char* name;
    const char* field;  // in the checkpoint's "run" section
    double value;       // written as a double, or as an integer when integral is true
    bool integral;
    const char* must_contain;
  };
  const Forgery forgeries[] = {
      {"NaN shear height (never reaches the target strain: ran forever)", "state.h_s", std::nan(""), false,
       "h_s = nan"},
      {"history length 1 (cut history.csv to 1 byte, exit 0)", "state.history_bytes", 1, true, "history.csv"},
      {"NaN shear timestep", "state.dt_shear", std::nan(""), false, "shear reference"},
  };
  int k = 0;
  for (const auto& f : forgeries) {
    INFO(f.name);
    const fs::path d = copy_of(mid, "c16_forged_" + std::to_string(k++));
    Checkpoint c = open_checkpoint(d / "checkpoint/state.bin");
    if (f.integral) c.set<std::uint64_t>(f.field, static_cast<std::uint64_t>(f.value));
    else c.set<double>(f.field, f.value);
    c.save();
    const auto before = contents(d);
    const auto r = triax("run --resume " + q(d) + " --quiet --no-plots", "", 60);
    INFO(r.err);
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains(f.must_contain) && Contains("forged"));
    CHECK(contents(d) == before);
  }
}

TEST_CASE("issue 16 cases 18, 8: a failed write ends the run with exit 2 naming the path, no temporary file left",
          "[safety][issue16]") {
  reference_run();
  const std::string run = "run '" + scenario() + "' " + sf() + " --quiet --no-plots --out ";
  // Beyond the file size limit (ulimit -f) the process died by SIGXFSZ, without a message; now the
  // write fails (EFBIG), is reported, and the run, which had no checkpoint yet, leaves nothing.
  const fs::path a = work_dir() / "c18_fsize";
  auto r = triax(run + q(a), "ulimit -f 1024; ");
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains(a.string() + "/checkpoint/state.bin") && Contains("File too large"));
  CHECK_FALSE(fs::exists(a));
  // Disk full at the first checkpoint: exit 2, the temporary file removed (it kept the disk full).
  const fs::path b = work_dir() / "c18_full_first";
  r = triax(run + q(b), fault("state.bin.tmp"));
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains(b.string() + "/checkpoint/state.bin") && Contains("No space left on device"));
  CHECK_FALSE(fs::exists(b));
  // Disk full at the final checkpoint (the third): the shear has finished, summary.json is written.
  const fs::path c = work_dir() / "c18_full_last";
  r = triax(run + q(c), fault("state.bin.tmp", 3));
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("state.bin") && Contains("No space left on device") && Contains("summary.json"));
  const std::string js = slurp(c / "summary.json");
  CHECK_THAT(js, Contains("\"status\": \"completed\"") && Contains("No space left on device") &&
                     Contains("\"peak_deviatoric_stress\""));
  CHECK(fs::exists(c / "checkpoint/state.bin"));  // the shear-start checkpoint
  // summary.json itself cannot be written: the run says so and prints it.
  const fs::path d = work_dir() / "c18_full_summary";
  r = triax(run + q(d), fault("summary.json.tmp"));
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains(d.string() + "/summary.json") && Contains("could not be written") &&
                        Contains("\"peak_deviatoric_stress\""));
  // 8: the atomic writes of snapshots and config.toml were caught nowhere (std::terminate).
  const fs::path e = work_dir() / "c18_full_vtp";
  r = triax(run + q(e), fault(".vtp.tmp"));
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("snap_00000.vtp") && Contains("No space left on device"));
  CHECK_THAT(slurp(e / "summary.json"), Contains("\"status\": \"failed\""));
  const fs::path f = work_dir() / "c18_full_config";
  r = triax(run + q(f), fault("config.toml.tmp"));
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains(f.string() + "/config.toml") && Contains("No space left on device"));
  CHECK_FALSE(fs::exists(f));
  for (const fs::path& p : {a, b, c, d, e, f}) CHECK(temporaries(p) == 0);
}

TEST_CASE("issue 16 case 5: a generated sample more than 10 % off sample.height is an error", "[safety][issue16]") {
  // porosity 0.3 is out of reach of the packing (it stops near 0.44): the sample comes out 26 % too high
  const fs::path d = work_dir() / "c5", s = work_dir() / "c5_sample.bin";
  const auto r = triax("run '" + scenario() + "' --set sample.porosity=0.3 --set 'sample.file=" + s.string() +
                       "' --out " + q(d) + " --quiet --no-plots");
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("sample.height") && Contains("sample.porosity") && Contains("10 %"));
  CHECK_FALSE(fs::exists(s));  // not saved for reuse
}

TEST_CASE("a sample saved by the lattice generation of before D16 is refused by the D16 generation", "[safety]") {
  // docs/model.md D16 changed the generation's defaults (start_size 0.7 -> 0.4, jitter xy -> xyz, mixing
  // 0 -> 5000 steps; test_config checks that they are the defaults). A sample file made before has no
  // generation fields in its fingerprint; the fingerprint lists them whenever they are not the old
  // lattice's values, so such a file matches the lattice keys only and a D16 run refuses it (exit 2)
  // instead of shearing a lattice sample. (This file's scene pins the lattice keys, hence the --set.)
  const std::string lattice = "--set sample.start_size=0.7 --set sample.jitter=xy --set sample.mixing_steps=0";
  const std::string d16 = "--set sample.start_size=0.4 --set sample.jitter=xyz --set sample.mixing_steps=5000";
  const fs::path s = work_dir() / "lattice_sample.bin";
  auto r = triax("run '" + scenario() + "' " + lattice + " --set 'sample.file=" + s.string() + "' --out " +
                 q(work_dir() / "lattice_a") + " --quiet --no-plots");
  INFO(r.err);
  REQUIRE(r.rc == 0);
  r = triax("run '" + scenario() + "' " + d16 + " --set 'sample.file=" + s.string() + "' --out " +
            q(work_dir() / "lattice_b") + " --quiet --no-plots");
  INFO(r.err);
  CHECK(r.rc == 2);
  CHECK_THAT(r.err, Contains("other sample settings") && Contains("start_size=0.4") && Contains("mixing_steps=5000"));
  const auto file_line = r.err.substr(r.err.find("file:"), r.err.find("scenario:") - r.err.find("file:"));
  CHECK_THAT(file_line, !Contains("start_size"));  // as in a file written before D16
  CHECK_FALSE(fs::exists(work_dir() / "lattice_b"));
  // the same keys again: accepted
  r = triax("run '" + scenario() + "' " + lattice + " --set 'sample.file=" + s.string() + "' --out " +
            q(work_dir() / "lattice_c") + " --quiet --no-plots");
  CHECK(r.rc == 0);
}
