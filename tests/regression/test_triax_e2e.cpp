// `triax run` end to end on a CI-sized scenario (issue 5): stage order, signs, every output file,
// byte-identical history for 1 and 2 threads, exact resume after SIGKILL and after SIGINT, and refusal
// (exit 2) of truncated, corrupted, foreign and incompatible checkpoints and sample files.
#include <catch2/catch.hpp>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>
#include <chrono>
#include <cmath>
#include <csignal>
#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <utility>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <thread>
#include <vector>
#include "dem/core/archive.hpp"

using Catch::Matchers::Contains;
using Catch::Matchers::WithinRel;
namespace fs = std::filesystem;

namespace {

// 1,100 spheres of 1.5-3 mm in a 20 x 40 mm cylinder, 3,828 membrane balls; density scaling so that the
// 0.5 % shear (through the peak at ~0.3 % and most of the bond breakage) takes ~5 k steps. The hold is
// capped, not converged: CI checks mechanics and files. The generation's cap is the one measured for the mixed
// sample of docs/model.md D16: its pack creeps and reaches the cap unsettled (every run of the spread), but
// near its porosity; with 30 k steps, one seed of 8 (paper.py --ci) packed 11 % too tall and was refused.
constexpr const char* kScenario = R"(name = "ci"
seed = 7
[sample]
diameter = 0.02
height = 0.04
n_particles = 0
d_min = 0.0015
d_max = 0.003
max_consolidation_steps = 200000
[loading]
confining_pressure = 1e6
target_axial_strain = 0.005
confine_ramp_steps = 2000
max_hold_steps = 3000
ramp_steps = 1000
[numerics]
density_scaling = 100
[output]
history_every = 200
snapshot_every_strain = 0.0025
checkpoint_every_seconds = 1
)";

fs::path work_dir() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("triax_e2e_" + std::to_string(::getpid()));
    fs::remove_all(p);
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

std::string scenario_file() {
  static const std::string p = [] {
    const fs::path f = work_dir() / "ci.toml";
    std::ofstream(f) << kScenario;
    return f.string();
  }();
  return p;
}

/// The binary under test: TRIAX_EXE, or the environment's TRIAX_TEST_EXE (another build).
std::string exe() {
  const char* e = std::getenv("TRIAX_TEST_EXE");
  return e && *e ? e : TRIAX_EXE;
}

/// The sample is generated once (by the first run) and shared by every run (sample.file).
std::string sample_set() { return "--set 'sample.file=" + (work_dir() / "sample.bin").string() + "'"; }

struct Result {
  int rc = -1;
  std::string err;
};

std::string command(const std::string& args) {
  return "'" + exe() + "' " + args + " 2>'" + (work_dir() / "stderr.txt").string() + "' </dev/null";
}

Result triax(const std::string& args) {
  const int st = std::system(command(args).c_str());
  Result r;
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  r.err = slurp(work_dir() / "stderr.txt");
  return r;
}

/// Starts triax in the background and sends `sig` after `seconds`; returns the exit status (or -signal).
int triax_signalled(const std::string& args, double seconds, int sig) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + command(args)).c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
  ::kill(pid, sig);
  int st = 0;
  ::waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -WTERMSIG(st);
}

/// triax in the background with its stderr in `err` (not the shared stderr.txt).
pid_t start(const std::string& args, const fs::path& err) {
  const std::string cmd = "exec '" + exe() + "' " + args + " 2>'" + err.string() + "' </dev/null";
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", cmd.c_str(), static_cast<char*>(nullptr));
    ::_exit(127);
  }
  return pid;
}
/// Polls until `done()` or `seconds` passed; false on timeout or if the process `pid` ended first.
template <class F> bool wait_until(pid_t pid, double seconds, F&& done) {
  const auto t0 = std::chrono::steady_clock::now();
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < seconds) {
    if (done()) return true;
    int st = 0;
    if (::waitpid(pid, &st, WNOHANG) == pid) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return false;
}
int stop(pid_t pid, int sig) {
  ::kill(pid, sig);
  int st = 0;
  ::waitpid(pid, &st, 0);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -WTERMSIG(st);
}
std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t k = text.find(what); k != std::string::npos; k = text.find(what, k + 1)) ++n;
  return n;
}
/// The inode of a file (a checkpoint is renamed into place: a new checkpoint is a new inode); 0 if none.
unsigned long long inode(const fs::path& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 ? static_cast<unsigned long long>(st.st_ino) : 0ull;
}
/// The step of "[resume] stage S, step N" in `text` (-1 if none).
long long resumed_step(const std::string& text) {
  const auto k = text.find("[resume] stage generate, step ");
  return k == std::string::npos ? -1 : std::stoll(text.substr(k + 30));
}

std::vector<std::vector<std::string>> read_csv(const fs::path& p) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(slurp(p));
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) f.push_back(cell);
    rows.push_back(f);
  }
  return rows;
}

/// summary.json without its timing fields (they differ between runs by design): wall_seconds,
/// particle_steps_per_second, threads, version and the timing_* keys.
std::string summary_without_timing(const fs::path& dir) {
  std::istringstream in(slurp(dir / "summary.json"));
  std::string line, out;
  while (std::getline(in, line))
    if (line.find("wall_seconds") == std::string::npos && line.find("particle_steps_per_second") == std::string::npos &&
        line.find("\"threads\"") == std::string::npos && line.find("\"version\"") == std::string::npos &&
        line.find("\"timing_") == std::string::npos)
      out += line + "\n";
  return out;
}

/// A checkpoint without its one timing value: the file with run.state.wall_seconds (the wall time of
/// the processes that ran it, different in every run by design) zeroed, and without the header's
/// checksum (which covers it). Everything else is compared byte for byte.
std::string checkpoint_without_timing(const fs::path& p) {
  const std::string file = slurp(p);
  REQUIRE(file.size() > 32);
  std::string payload = file.substr(32);
  int found = 0;
  for (const dem::core::FieldInfo& f : dem::core::list_fields(payload, p.string()))
    if (f.section == "run" && f.name == "state.wall_seconds") {
      std::memset(payload.data() + f.offset, 0, static_cast<std::size_t>(f.size));
      ++found;
    }
  CHECK(found == 1);
  return file.substr(0, 24) + payload;
}

/// The reference uninterrupted run (2 threads), made once.
const fs::path& reference_run() {
  static const fs::path dir = [] {
    const fs::path d = work_dir() / "ref";
    const auto r =
        triax("run '" + scenario_file() + "' --out '" + d.string() + "' --threads 2 --quiet " + sample_set());
    INFO(r.err);
    REQUIRE(r.rc == 0);
    return d;
  }();
  return dir;
}

/// Wall seconds of a finished run (its summary.json).
double run_wall_seconds(const fs::path& dir) {
  const std::string s = slurp(dir / "summary.json");
  const std::string key = "\"wall_seconds\": ";
  const auto p = s.find(key);
  REQUIRE(p != std::string::npos);
  return std::strtod(s.c_str() + p + key.size(), nullptr);
}

/// Runs `triax run ... --out <dir>` and sends `sig` at `fraction` of the reference run's wall time, so
/// that the signal lands mid-run on a machine of any speed. If the run had already finished (exit 0),
/// or, with `need_checkpoint`, had not written its first checkpoint yet, it tries again in a fresh
/// directory, earlier or later (the VM's speed drifts between runs). Returns the exit status (or
/// -signal) of the last attempt and its directory.
std::pair<int, fs::path> triax_signalled_mid_run(const std::string& name, const std::string& args_before_out,
                                                 const std::string& args_after_out, double fraction, int sig,
                                                 bool need_checkpoint) {
  double t = std::max(0.3, fraction * run_wall_seconds(reference_run()));
  int rc = 0;
  fs::path d;
  for (int attempt = 0; attempt < 6; ++attempt) {
    d = work_dir() / (name + "_" + std::to_string(attempt));
    fs::remove_all(d);
    rc = triax_signalled(args_before_out + " --out '" + d.string() + "' " + args_after_out, t, sig);
    if (rc == 0) {
      t *= 0.6;  // finished before the signal
    } else if (need_checkpoint && !fs::exists(d / "checkpoint/state.bin")) {
      t *= 1.5;  // killed before the first checkpoint
    } else {
      break;
    }
  }
  return {rc, d};
}

}  // namespace

TEST_CASE("triax run: stages in order, compression-positive signs, every output written and parseable", "[e2e]") {
  const fs::path& d = reference_run();
  for (const char* f : {"config.toml", "history.csv", "summary.json", "checkpoint/state.bin", "snapshots/triax.pvd"})
    CHECK(fs::exists(d / f));
  CHECK(fs::exists(work_dir() / "sample.bin"));

  const auto rows = read_csv(d / "history.csv");
  REQUIRE(rows.size() > 10);
  std::map<std::string, std::size_t> col;
  for (std::size_t k = 0; k < rows[0].size(); ++k) col[rows[0][k]] = k;
  for (const char* c : {"step",
                        "time",
                        "stage",
                        "axial_strain",
                        "volumetric_strain",
                        "deviatoric_stress",
                        "sigma1",
                        "sigma3_applied",
                        "sigma3_measured",
                        "sample_volume",
                        "platen_force_top",
                        "platen_force_bottom",
                        "n_contacts",
                        "n_bonds_intact",
                        "n_bonds_broken",
                        "coordination_number",
                        "porosity",
                        "kinetic_energy",
                        "unbalanced_force_ratio",
                        "dt"})
    CHECK(col.count(c) == 1);
  // history.json describes exactly these columns, in this order (one table writes both)
  {
    const std::string side = slurp(d / "history.json");
    std::size_t pos = 0;
    for (std::size_t k = 0; k < rows[0].size(); ++k) {
      const std::string key = "\"" + rows[0][k] + "\": {\n      \"index\": " + std::to_string(k) + ",";
      const std::size_t at = side.find(key, pos);
      CHECK(at != std::string::npos);
      if (at != std::string::npos) pos = at;
    }
    CHECK(side.find("\"index\": " + std::to_string(rows[0].size()) + ",") == std::string::npos);
    // schema 2: sigma3_membrane_contact over the current lateral surface (membrane_lateral_area)
    CHECK(side.find("\"schema_version\": 2") != std::string::npos);
    CHECK(col.count("membrane_lateral_area") == 1);
  }
  // stage order confine -> hold -> shear, steps increasing, strain monotone in shear
  const std::vector<std::string> order = {"confine", "hold", "shear"};
  std::size_t stage_idx = 0;
  double last_step = -1, last_ea = -1;
  int shear_rows = 0;
  for (std::size_t r = 1; r < rows.size(); ++r) {
    REQUIRE(rows[r].size() == rows[0].size());
    const std::string& st = rows[r][col["stage"]];
    while (stage_idx < order.size() && order[stage_idx] != st) ++stage_idx;
    REQUIRE(stage_idx < order.size());  // never goes back to an earlier stage
    const double step = std::stod(rows[r][col["step"]]);
    CHECK(step > last_step);
    last_step = step;
    CHECK(std::stod(rows[r][col["sigma1"]]) > 0);  // compression positive
    // once the pressure is on, the measurement spheres feel compression in every direction
    if (st != "confine") CHECK(std::stod(rows[r][col["sigma3_measured"]]) > 0);
    if (st == "shear") {
      const double ea = std::stod(rows[r][col["axial_strain"]]);
      CHECK(ea >= last_ea);
      last_ea = ea;
      ++shear_rows;
      if (ea > 0.002) CHECK(std::stod(rows[r][col["deviatoric_stress"]]) > 0);  // q > 0 once loading
    }
  }
  CHECK(stage_idx == 2);
  CHECK(shear_rows >= 5);
  // docs/model.md §6 case 16 (hydrostatic hold, measurement spheres): sigma3 near p at the end of the hold.
  // This CI hold is capped at 3,000 steps, not converged, and the state it reaches is one trajectory's:
  // over 8 runs of this scene (seeds 1-6, timestep_safety 0.8 (1 + k 1e-14), k = 1, 2; spread.py) |sigma3 -
  // p| / p at the end of the hold was 4.0 % .. 11.2 % with the mixed, consolidated sample of D16
  // (2026-12-24; 0.6 % .. 8.0 % on the lattice sample with the latex sleeve, 0.1 % .. 7.1 % with the linear
  // sleeve before). The bound is 1.5 x the largest.
  double s3_hold = -1;
  for (std::size_t r = 1; r < rows.size(); ++r)
    if (rows[r][col["stage"]] == "hold") s3_hold = std::stod(rows[r][col["sigma3_measured"]]);
  CHECK(std::fabs(s3_hold - 1e6) / 1e6 < 0.17);
  CHECK(last_ea >= 0.005);

  const std::string js = slurp(d / "summary.json");
  for (const char* k :
       {"peak_deviatoric_stress", "axial_strain_at_peak", "axial_strain_at_max_dilation_rate", "max_sigma3_deviation",
        "final_volumetric_strain", "steps", "wall_seconds", "particle_steps_per_second", "n_sample", "n_membrane",
        "bonds_initial", "bonds_broken", "threads", "version", "status", "timing_shear_membrane_share"})
    CHECK_THAT(js, Contains(std::string("\"") + k + "\""));
  CHECK_THAT(js, Contains("\"status\": \"completed\""));
  // the paper's bonds: every strength the key's value (bonds.strength_scatter = 0)
  CHECK_THAT(js, Contains("\"bond_strength_factor_mean\": 1,") && Contains("\"bond_strength_factor_cov\": 0,"));
  // the default capped ends of docs/model.md D16 (strengths x 2 within 5 mm of a platen face)
  CHECK_THAT(js, !Contains("\"bonds_capped\": 0,") && Contains("\"bonds_capped\": "));

  // snapshots: the .pvd lists existing .vtp files, each with every particle (the membrane's ball
  // count follows the generated sample's height, so it is read from the summary, not assumed)
  auto summary_count = [&](const std::string& key) {
    const auto p = js.find("\"" + key + "\": ");
    REQUIRE(p != std::string::npos);
    return std::stol(js.substr(p + key.size() + 4));
  };
  const long n_points = summary_count("n_sample") + summary_count("n_membrane");
  CHECK(summary_count("n_sample") == 1100);
  const std::string pvd = slurp(d / "snapshots/triax.pvd");
  int n_vtp = 0;
  for (const auto& e : fs::directory_iterator(d / "snapshots"))
    if (e.path().extension() == ".vtp") {
      ++n_vtp;
      CHECK_THAT(pvd, Contains(e.path().filename().string()));
      const std::string v = slurp(e.path());
      CHECK_THAT(v, Contains("NumberOfPoints=\"" + std::to_string(n_points) + "\""));
      CHECK_THAT(v, Contains("rotation") && Contains("bonds_intact") && Contains("kind"));
      // beside it, the slab stress profile: ten tenths holding every sample sphere (a centre cannot
      // leave the space between the platens), finite stresses
      std::string name = e.path().filename().string();
      name.replace(0, 4, "stress").replace(name.size() - 4, 4, ".csv");
      std::istringstream csv(slurp(d / "snapshots" / name));
      std::string line;
      std::getline(csv, line);
      CHECK(line == "slab,z_lo,z_hi,n_spheres,volume,sxx,syy,szz,syz,sxz,sxy,s1,s2,s3,s_h,t_membrane");
      long n_rows = 0, spheres = 0;
      while (std::getline(csv, line)) {
        ++n_rows;
        std::vector<double> f;
        std::istringstream ls(line);
        for (std::string x; std::getline(ls, x, ',');) f.push_back(std::stod(x));
        REQUIRE(f.size() == 16);
        spheres += static_cast<long>(f[3]);
        for (double x : f) CHECK(std::isfinite(x));
        CHECK(f[4] > 0);
      }
      CHECK(n_rows == 10);
      CHECK(spheres == summary_count("n_sample"));
    }
  CHECK(n_vtp >= 3);  // shear start, 0.25 %, 0.5 %
  // beside each snapshot, the sleeve row by row (membrane_NNNNN.csv). The last is the run's end state,
  // which the last history row reports too: the rows' contact forces add up to the history's membrane
  // traction times the lateral area, and the rows' largest penetration measure is the history's (the
  // same contacts summed by row, so rounding only: 1e-9).
  {
    char name[32];
    std::snprintf(name, sizeof name, "membrane_%05d.csv", n_vtp - 1);
    std::istringstream csv(slurp(d / "snapshots" / name));
    std::string line;
    std::getline(csv, line);
    CHECK(
        line ==
        "row,z_mean,loaded,r_centre,band,f_pressure,f_contact,contact_over_pressure,traction,axial_force,hoop_tension,"
        "n_growth,penetration_depth");
    long n_mrows = 0, n_loaded = 0;
    double f_contact = 0, depth = -1e300, z_prev = -1e300;
    while (std::getline(csv, line)) {
      std::vector<double> f;
      std::istringstream ls(line);
      for (std::string x; std::getline(ls, x, ',');) f.push_back(std::stod(x));
      REQUIRE(f.size() == 13);
      CHECK(f[0] == static_cast<double>(n_mrows++));
      CHECK(f[1] > z_prev);  // rows in order of height
      z_prev = f[1];
      n_loaded += f[2] == 1 ? 1 : 0;
      CHECK((f[2] == 1) == (f[4] > 0));  // loaded = a band between the platens
      CHECK(f[3] > 0);
      CHECK(f[5] >= 0);
      f_contact += f[6];
      if (!std::isnan(f[12])) depth = std::max(depth, f[12]);
    }
    CHECK(n_loaded > 0);
    CHECK(summary_count("n_membrane") % n_mrows == 0);
    const auto& last = rows.back();
    const double expect =
        std::stod(last[col["sigma3_membrane_contact"]]) * std::stod(last[col["membrane_lateral_area"]]);
    CHECK_THAT(f_contact, WithinRel(expect, 1e-9));
    CHECK_THAT(depth, WithinRel(std::stod(last[col["membrane_penetration_depth"]]), 1e-9));
  }
  // plots: written when matplotlib is available (the run succeeds without it and says so)
  if (std::system("/usr/bin/python3 -c 'import matplotlib' >/dev/null 2>&1") == 0) {
    for (const char* p : {"q_vs_strain.png", "volumetric_strain.png", "sigma3.png", "bonds_broken.png"})
      CHECK(fs::exists(d / "plots" / p));
  } else {
    WARN("matplotlib not found: plots not checked");
  }
  // the resolved configuration re-runs as is
  CHECK(triax("check '" + (d / "config.toml").string() + "'").rc == 0);
}

TEST_CASE("triax run: numerical trouble (membrane far too soft at 12 MPa) stops with exit 3 and a diagnosis",
          "[e2e][numerical]") {
  reference_run();  // makes the shared sample
  const fs::path d = work_dir() / "soft";
  const auto r = triax("run '" + scenario_file() + "' --out '" + d.string() + "' --quiet --no-plots " + sample_set() +
                       " --set membrane.kn=1e3 --set membrane.ks=1e3 --set loading.confining_pressure=12e6");
  CHECK(r.rc == 3);
  CHECK_THAT(r.err, Contains("numerical failure") && Contains("step") && Contains("particle"));
  CHECK(fs::exists(d / "checkpoint/state.bin"));  // the last good checkpoint is kept
  CHECK_THAT(slurp(d / "summary.json"), Contains("\"status\": \"numerical_failure\""));
}

TEST_CASE("triax run: loading.shear_platens = both closes the platens symmetrically at the same strain rate",
          "[e2e][shear_platens]") {
  // Each platen moves toward the middle at half of loading.platen_velocity: after the same number of
  // shear steps the sample has shortened as much as with the top platen alone (the closing speed is the
  // key's), and the bottom platen has risen by what the top one fell (the mid-height stays put). The
  // platen heights are the first and last slab bounds of the snapshots' stress profiles.
  reference_run();  // makes the shared sample
  const std::string keys = " --set loading.target_axial_strain=0.001 --set output.snapshot_every_strain=0.0005";
  const fs::path dt = work_dir() / "platens_top", db = work_dir() / "platens_both";
  auto r = triax("run '" + scenario_file() + "' --out '" + dt.string() + "' --quiet --no-plots " + sample_set() + keys);
  REQUIRE(r.rc == 0);
  r = triax("run '" + scenario_file() + "' --out '" + db.string() + "' --quiet --no-plots " + sample_set() + keys +
            " --set loading.shear_platens=both");
  INFO(r.err);
  REQUIRE(r.rc == 0);
  auto platens = [](const fs::path& f) {  // (z_bottom, z_top) from a stress_NNNNN.csv
    const auto rows = read_csv(f);
    REQUIRE(rows.size() >= 3);                                                           // header + slabs
    return std::pair<double, double>{std::stod(rows[1][1]), std::stod(rows.back()[2])};  // z_lo 0, z_hi last
  };
  const auto [b0, t0] = platens(db / "snapshots/stress_00000.csv");
  const auto [b1, t1] = platens(db / "snapshots/stress_00002.csv");
  const auto [tb0, tt0] = platens(dt / "snapshots/stress_00000.csv");
  const auto [tb1, tt1] = platens(dt / "snapshots/stress_00002.csv");
  CHECK(b0 == tb0);  // the same state at the start of shear
  CHECK(t0 == tt0);
  CHECK(tb1 == tb0);                              // top only: the bottom platen stays
  CHECK(b1 - b0 > 0.25 * 0.001 * (t0 - b0));      // both: the bottom one rises ...
  CHECK_THAT(b1 - b0, WithinRel(t0 - t1, 1e-6));  // ... by what the top one falls (to round-off)
  // the snapshot at 0.1 % comes at the same step in both runs (the same closing speed): the same shortening
  CHECK_THAT((t0 - b0) - (t1 - b1), WithinRel((tt0 - tb0) - (tt1 - tb1), 1e-6));
}

TEST_CASE("triax run: output intervals never change the trajectory", "[e2e][intervals]") {
  // history_every 300 instead of 200 and snapshots every 0.3 % instead of 0.25 %: the rows at the steps
  // both write (multiples of 600) are byte-identical, and so is the end (health checks, the timestep
  // control and the hold's end run every numerics.check_every steps, not at output rows).
  const fs::path& ref = reference_run();
  const fs::path d = work_dir() / "intervals";
  const auto r = triax("run '" + scenario_file() + "' --out '" + d.string() + "' --threads 2 --quiet --no-plots " +
                       sample_set() + " --set output.history_every=300 --set output.snapshot_every_strain=0.003");
  INFO(r.err);
  REQUIRE(r.rc == 0);
  auto by_step = [](const fs::path& p) {
    std::map<unsigned long long, std::string> m;
    std::istringstream in(slurp(p));
    std::string line;
    std::getline(in, line);  // header
    while (std::getline(in, line)) m[std::stoull(line.substr(0, line.find(',')))] = line;
    return m;
  };
  const auto a = by_step(ref / "history.csv"), b = by_step(d / "history.csv");
  int common = 0;
  for (const auto& [step, line] : a)
    if (step % 600 == 0 && b.count(step)) {
      ++common;
      CHECK(b.at(step) == line);
    }
  CHECK(common >= 5);
  CHECK(a.rbegin()->first == b.rbegin()->first);  // the same last step
  CHECK(a.rbegin()->second == b.rbegin()->second);
}

TEST_CASE("triax run: --threads 1 and --threads 2 give byte-identical history.csv", "[e2e][threads]") {
  const fs::path& ref = reference_run();
  const fs::path d = work_dir() / "t1";
  const auto r =
      triax("run '" + scenario_file() + "' --out '" + d.string() + "' --threads 1 --quiet --no-plots " + sample_set());
  REQUIRE(r.rc == 0);
  CHECK(slurp(d / "history.csv") == slurp(ref / "history.csv"));
  CHECK(summary_without_timing(d) == summary_without_timing(ref));
}

TEST_CASE("triax run: two identical runs write byte-identical checkpoint/state.bin and sample.bin",
          "[e2e][reproducible]") {
  // Issue 17 item 5: the files hold values only, no padding bytes (which differed between runs). The
  // second run generates the sample again into the same sample.file (the reference's moved aside), so
  // even its configuration is the same; the checkpoints differ in run.state.wall_seconds only (timing).
  const fs::path& ref = reference_run();
  const fs::path sample = work_dir() / "sample.bin", kept = work_dir() / "sample_ref.bin";
  REQUIRE(fs::exists(sample));
  fs::rename(sample, kept);
  const fs::path d = work_dir() / "again";
  const auto r =
      triax("run '" + scenario_file() + "' --out '" + d.string() + "' --threads 2 --quiet --no-plots " + sample_set());
  INFO(r.err);
  const bool generated = r.rc == 0 && fs::exists(sample);
  const bool same_sample = generated && slurp(sample) == slurp(kept);
  fs::rename(kept, sample);  // the other tests share the reference's sample
  REQUIRE(generated);
  CHECK(same_sample);
  CHECK(slurp(d / "history.csv") == slurp(ref / "history.csv"));
  CHECK(checkpoint_without_timing(d / "checkpoint/state.bin") ==
        checkpoint_without_timing(ref / "checkpoint/state.bin"));
}

TEST_CASE("triax run: sample.contact_law = hertz_mindlin with rolling resistance runs every stage, threads 1 == 2",
          "[e2e][threads][hertz]") {
  // Issue 17: Hertz-Mindlin (Tsuji dashpots, e = 0.5) and type C rolling resistance from scenario keys.
  // Rolling resistance packs looser (porosity ~0.48 measured on the lattice generation), hence
  // sample.porosity; the lattice generation of before docs/model.md D16, because with rolling resistance
  // the mixed one does not settle at this size within the cap (porosity 0.546 measured, refused as 13 %
  // too tall; test_cross_isa.sh, 2026-12-24). The two runs share
  // the sample (generated by the first); its fingerprint names the law, so the linear scenario refuses it.
  // With scattered bond strengths (bonds.strength_scatter, docs/model.md §4.5), so that they are shown
  // to reach the bonds and to keep threads 1 == 2; and with capped ends (bonds.end_strength_factor,
  // end_zone: the bonds centred within 4 mm of a platen face twice as strong).
  const fs::path& ref = reference_run();
  const std::string sample = (work_dir() / "sample_hertz.bin").string();
  const std::string keys =
      "--set sample.contact_law=hertz_mindlin --set sample.restitution=0.5 "
      "--set sample.rolling_friction=0.1 --set sample.porosity=0.48 --set bonds.strength_scatter=0.3 "
      "--set sample.start_size=0.7 --set sample.jitter=xy --set sample.mixing_steps=0 "
      "--set bonds.end_strength_factor=2 --set bonds.end_zone=0.004 "
      "--set 'sample.file=" +
      sample + "'";
  const fs::path d2 = work_dir() / "hertz_t2", d1 = work_dir() / "hertz_t1";
  const auto r2 =
      triax("run '" + scenario_file() + "' --out '" + d2.string() + "' --threads 2 --quiet --no-plots " + keys);
  INFO(r2.err);
  REQUIRE(r2.rc == 0);
  const auto r1 =
      triax("run '" + scenario_file() + "' --out '" + d1.string() + "' --threads 1 --quiet --no-plots " + keys);
  REQUIRE(r1.rc == 0);
  const std::string h = slurp(d2 / "history.csv");
  CHECK(h == slurp(d1 / "history.csv"));
  CHECK(summary_without_timing(d1) == summary_without_timing(d2));
  CHECK(h != slurp(ref / "history.csv"));
  CHECK_THAT(h, Contains(",shear,"));
  CHECK_THAT(slurp(d2 / "config.toml"),
             Contains("contact_law = \"hertz_mindlin\"") && Contains("rolling_friction = 0.1"));
  // The realised strength factors: N(1, 0.3) floored at 0.1 has mean 1.000 and CoV 0.300 (the floor
  // clips z < -3, 0.1 %). The draw is a hash of the pair's ids, so this sample gives the same factors on
  // every machine.
  const std::string js = slurp(d2 / "summary.json");
  auto summary_real = [&](const std::string& key) {
    const auto p = js.find("\"" + key + "\": ");
    REQUIRE(p != std::string::npos);
    return std::stod(js.substr(p + key.size() + 4));
  };
  // The capped bonds: the two 4 mm end zones of this 40 mm sample, measured 110 of its 339 bonds (32 %).
  // More than the zones' 20 % of the height: in this loose sample the spheres pressed against the platens
  // are the best bonded (its end tenths hold 2.5x the interior's bonds per sphere,
  // profile_start_of_shear.csv). The bounds 20-45 % fail if the zone were measured from anything but the
  // platen faces (0 or all bonds) or at one end only (~16 %). The scatter statistics are over the other
  // 229 bonds: standard errors 0.020 (mean) and 0.014 (standard deviation), bounds 3 of them (measured
  // 1.0031, 0.3067).
  const double capped = summary_real("bonds_capped"), n_bonds = summary_real("bonds_initial");
  CHECK(capped >= 0.20 * n_bonds);
  CHECK(capped <= 0.45 * n_bonds);
  CHECK(std::fabs(summary_real("bond_strength_factor_mean") - 1) < 0.060);
  CHECK(std::fabs(summary_real("bond_strength_factor_cov") - 0.3) < 0.042);
  const auto bad = triax("run '" + scenario_file() + "' --out '" + (work_dir() / "hertz_refused").string() +
                         "' --quiet --no-plots --set 'sample.file=" + sample + "'");
  CHECK(bad.rc == 2);
  CHECK_THAT(bad.err, Contains("other sample settings") && Contains("contact_law="));
}

TEST_CASE("triax run: killed with SIGKILL and resumed, the run ends byte-identical", "[e2e][resume]") {
  const fs::path& ref = reference_run();
  for (double frac : {0.3, 0.7}) {  // of the reference run's wall time
    const auto [rc, d] = triax_signalled_mid_run(
        "kill_" + std::to_string(static_cast<int>(frac * 10)), "run '" + scenario_file() + "'",
        "--threads 2 --quiet --no-plots " + sample_set(), frac, SIGKILL, /*need_checkpoint=*/true);
    CHECK(rc == -SIGKILL);
    REQUIRE(fs::exists(d / "checkpoint/state.bin"));
    const auto r = triax("run --resume '" + d.string() + "' --quiet --no-plots");
    INFO(r.err);
    REQUIRE(r.rc == 0);
    CHECK(slurp(d / "history.csv") == slurp(ref / "history.csv"));
    CHECK(summary_without_timing(d) == summary_without_timing(ref));
  }
}

TEST_CASE(
    "triax run: interrupted during generation (SIGINT honoured within a second, then SIGKILL) and resumed, "
    "the run ends byte-identical",
    "[e2e][resume][generation]") {
  // Issue 16 case 14: a signal during generation was acted on only when the generation ended, and
  // generation wrote no checkpoint. The run generates its own sample here (another sample.file), with
  // checkpoints every 0.05 s (history.csv and summary.json do not depend on that interval).
  const fs::path& ref = reference_run();
  const fs::path d = work_dir() / "gen_kill", sample = work_dir() / "gen_kill_sample.bin";
  const std::string args = "run '" + scenario_file() + "' --out '" + d.string() + "' --threads 2 --no-plots " +
                           "--set 'sample.file=" + sample.string() + "' --set output.checkpoint_every_seconds=0.05";
  const fs::path ck = d / "checkpoint/state.bin";
  // 1. SIGINT once the generation has reported progress past its start.
  const fs::path e1 = work_dir() / "gen_kill_1.txt";
  pid_t pid = start(args, e1);
  REQUIRE(wait_until(pid, 120, [&] { return count(slurp(e1), "[generate] ") >= 3; }));
  const auto t0 = std::chrono::steady_clock::now();
  const int rc1 = stop(pid, SIGINT);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  INFO(slurp(e1));
  CHECK(rc1 == 130);
  CHECK(took < 1.0);
  CHECK_THAT(slurp(e1), Contains("interrupted by signal 2") && Contains("(stage generate)"));
  REQUIRE_FALSE(fs::exists(sample));  // still generating
  REQUIRE(fs::exists(ck));
  CHECK_THAT(slurp(d / "summary.json"), Contains("\"status\": \"interrupted\""));
  // 2. Resumed, then killed (SIGKILL) after it has written a checkpoint of its own, still generating.
  const unsigned long long first = inode(ck);
  const fs::path e2 = work_dir() / "gen_kill_2.txt";
  pid = start("run --resume '" + d.string() + "' --no-plots", e2);
  REQUIRE(wait_until(pid, 120, [&] { return inode(ck) != first && inode(ck) != 0; }));
  CHECK(stop(pid, SIGKILL) == -SIGKILL);
  const std::string log2 = slurp(e2);
  INFO(log2);
  REQUIRE(resumed_step(log2) > 0);
  REQUIRE(log2.find("[generate] done") == std::string::npos);
  REQUIRE_FALSE(fs::exists(sample));
  // 3. Resumed to the end, from the later checkpoint: byte-identical to the uninterrupted run.
  const auto r = triax("run --resume '" + d.string() + "' --no-plots");
  const std::string log3 = r.err;
  INFO(log3);
  REQUIRE(r.rc == 0);
  CHECK(resumed_step(log3) > resumed_step(log2));
  CHECK(fs::exists(sample));
  CHECK(slurp(d / "history.csv") == slurp(ref / "history.csv"));
  CHECK(summary_without_timing(d) == summary_without_timing(ref));
}

TEST_CASE("triax run: SIGINT writes a checkpoint and exits 130; the resumed run ends byte-identical", "[e2e][resume]") {
  const fs::path& ref = reference_run();
  const auto [rc, d] = triax_signalled_mid_run("sigint", "run '" + scenario_file() + "'",
                                               "--threads 2 --quiet --no-plots " + sample_set(), 0.5, SIGINT,
                                               /*need_checkpoint=*/false);
  CHECK(rc == 130);
  CHECK_THAT(slurp(d / "summary.json"), Contains("\"status\": \"interrupted\""));
  const auto r = triax("run --resume '" + d.string() + "' --quiet --no-plots");
  REQUIRE(r.rc == 0);
  CHECK(slurp(d / "history.csv") == slurp(ref / "history.csv"));
  CHECK(summary_without_timing(d) == summary_without_timing(ref));
}

TEST_CASE("triax run: bad checkpoints and sample files are refused with exit 2", "[e2e][malformed]") {
  const fs::path& ref = reference_run();
  const std::string good = slurp(ref / "checkpoint/state.bin");
  auto with_checkpoint = [&](const std::string& name, const std::string& bytes) {
    const fs::path d = work_dir() / name;
    fs::create_directories(d / "checkpoint");
    fs::copy_file(ref / "config.toml", d / "config.toml", fs::copy_options::overwrite_existing);
    fs::copy_file(ref / "history.csv", d / "history.csv", fs::copy_options::overwrite_existing);
    std::ofstream(d / "checkpoint/state.bin", std::ios::binary | std::ios::trunc) << bytes;
    return triax("run --resume '" + d.string() + "' --quiet --no-plots");
  };
  SECTION("truncated") {
    const auto r = with_checkpoint("ck_trunc", good.substr(0, good.size() / 2));
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("truncated"));
  }
  SECTION("corrupted") {
    std::string bad = good;
    bad[bad.size() / 2] = static_cast<char>(bad[bad.size() / 2] ^ 0x5a);
    const auto r = with_checkpoint("ck_corrupt", bad);
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("checksum"));
  }
  SECTION("foreign") {
    const auto r = with_checkpoint("ck_foreign", slurp(work_dir() / "sample.bin"));
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("not a TRXCKPT1 file"));
    const auto r2 = with_checkpoint("ck_garbage", std::string(100, '\x07'));
    CHECK(r2.rc == 2);
  }
  SECTION("incompatible version") {
    std::string bad = good;
    REQUIRE(bad[8] == 3);                    // the header's version field: format 3, named sections
    bad[8] = static_cast<char>(bad[8] + 1);  // a newer format
    auto r = with_checkpoint("ck_version", bad);
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("format version 4") && Contains("newer build") && Contains("format version 3"));
    bad[8] = 2;  // the format before named sections (raw structs)
    r = with_checkpoint("ck_version_old", bad);
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("format version 2") && Contains("older build") && Contains("format version 3"));
    std::string old_sample = slurp(work_dir() / "sample.bin");
    REQUIRE(old_sample[8] == 2);  // samples: format 2, named sections
    old_sample[8] = 1;
    const fs::path f = work_dir() / "old_sample.bin";
    std::ofstream(f, std::ios::binary | std::ios::trunc) << old_sample;
    r = triax("run '" + scenario_file() + "' --out '" + (work_dir() / "old_sample_run").string() +
              "' --quiet --set 'sample.file=" + f.string() + "'");
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("sample.file") && Contains("format version 1") && Contains("older build") &&
                          Contains("format version 2"));
  }
  SECTION("checkpoint of another configuration") {
    const fs::path d = work_dir() / "ck_other";
    with_checkpoint("ck_other", good);
    std::string cfg = slurp(d / "config.toml");
    const auto pos = cfg.find("confining_pressure = ");
    REQUIRE(pos != std::string::npos);
    cfg.replace(pos, cfg.find('\n', pos) - pos, "confining_pressure = 2e6");
    std::ofstream(d / "config.toml", std::ios::trunc) << cfg;
    const auto r = triax("run --resume '" + d.string() + "' --quiet --no-plots");
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("another configuration"));
  }
  SECTION("corrupted or mismatched sample file") {
    const std::string s = slurp(work_dir() / "sample.bin");
    const fs::path bad = work_dir() / "bad_sample.bin";
    std::ofstream(bad, std::ios::binary | std::ios::trunc) << s.substr(0, s.size() - 10);
    auto r = triax("run '" + scenario_file() + "' --out '" + (work_dir() / "bs").string() +
                   "' --quiet --set 'sample.file=" + bad.string() + "'");
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("sample.file") && Contains("truncated"));
    r = triax("run '" + scenario_file() + "' --out '" + (work_dir() / "bs2").string() + "' --quiet " + sample_set() +
              " --set sample.friction=0.4");
    CHECK(r.rc == 2);
    CHECK_THAT(r.err, Contains("other sample settings"));
  }
}
