// Output writers of `triax run` (issue 5): VTK snapshots, the .pvd collection, summary JSON, atomic
// writes and the plot script.
#include <catch2/catch.hpp>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>
#include "dem/core/bond_store.hpp"
#include "dem/core/simulation.hpp"
#include "config.hpp"
#include "output.hpp"
#include "run_dir.hpp"

using namespace dem;
using namespace dem::scenarios;
using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

fs::path work_dir() {
  static const fs::path d = [] {
    fs::path p = fs::temp_directory_path() / ("triax_output_test_" + std::to_string(::getpid()));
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

core::ParticleSpec ball(Real x, Real y, Real z, Real r, std::uint8_t group) {
  core::ParticleSpec s;
  s.x = x;
  s.y = y;
  s.z = z;
  s.radius = r;
  s.density = 2650;
  s.k_n = s.k_s = 1e7;
  s.mu = 0.5;
  s.group = group;
  return s;
}

/// Attributes and whitespace-separated values of the DataArray named `name` ("" if absent).
struct Array {
  std::string open_tag;
  std::vector<std::string> values;
};
Array data_array(const std::string& xml, const std::string& name) {
  Array a;
  const std::size_t k = xml.find("Name=\"" + name + "\"");
  if (k == std::string::npos) return a;
  const std::size_t b = xml.rfind("<DataArray", k), e = xml.find('>', k);
  const std::size_t close = xml.find("</DataArray>", e);
  a.open_tag = xml.substr(b, e + 1 - b);
  std::istringstream in(xml.substr(e + 1, close - e - 1));
  for (std::string v; in >> v;) a.values.push_back(v);
  return a;
}

std::size_t count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}

bool no_temp_files(const fs::path& dir) {
  for (const auto& e : fs::directory_iterator(dir))
    if (e.path().filename().string().find(".tmp") != std::string::npos) return false;
  return true;
}

}  // namespace

TEST_CASE("write_vtp: all particles, all arrays, the right number of values", "[unit][output]") {
  core::Simulation sim;
  std::vector<core::ParticleSpec> specs;
  for (int k = 0; k < 5; ++k) specs.push_back(ball(0.002 * k, 0.001 * k, -0.003 * k, 1e-3 + 1e-4 * k, k < 3 ? 0 : 1));
  sim.add_particles(specs);
  auto& ps = sim.particles();
  REQUIRE(ps.size() == 5);
  REQUIRE(ps.padded_size() >= 5);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    ps.vx[i] = 0.1 * static_cast<Real>(i);
    ps.vy[i] = -0.2;
    ps.vz[i] = 1.0 / 3.0;
    ps.rot_x[i] = 3.0;
    ps.rot_y[i] = 4.0;
    ps.rot_z[i] = 0.0;
  }
  core::BondStore bonds(sim);
  core::ParallelBondParams pb;
  pb.k_n_bar = pb.k_s_bar = 1e12;
  bonds.add_parallel_bond(0, 1, pb);
  bonds.add_parallel_bond(1, 2, pb);
  bonds.add_parallel_bond(3, 4, pb);
  bonds.is_intact[2] = 0;  // as if broken (only the flag is read)
  SnapshotFields f;
  f.bonds_intact = bonds_per_particle(ps, bonds);
  CHECK(f.bonds_intact == std::vector<std::int32_t>{1, 2, 1, 0, 0});

  const fs::path path = work_dir() / "snap.vtp";
  write_vtp(path.string(), ps, f);
  CHECK(no_temp_files(work_dir()));
  const std::string xml = slurp(path);
  CHECK_THAT(xml, Contains("<VTKFile type=\"PolyData\"") && Contains("NumberOfPoints=\"5\"") &&
                      Contains("NumberOfVerts=\"5\"") && Contains("</VTKFile>"));
  CHECK(count(xml, "<DataArray") == count(xml, "</DataArray>"));
  const struct {
    const char* name;
    const char* type;
    std::size_t components;
  } expected[] = {{"radius", "Float64", 1},     {"velocity", "Float64", 3},
                  {"rotation", "Float64", 3},   {"rotation_magnitude", "Float64", 1},
                  {"id", "Int64", 1},           {"kind", "Int32", 1},
                  {"bonds_intact", "Int32", 1}, {"Points", "Float64", 3},
                  {"connectivity", "Int64", 1}, {"offsets", "Int64", 1}};
  for (const auto& e : expected) {
    INFO(e.name);
    const Array a = data_array(xml, e.name);
    CHECK_THAT(a.open_tag, Contains(std::string("type=\"") + e.type + "\"") && Contains("format=\"ascii\""));
    if (e.components > 1) CHECK_THAT(a.open_tag, Contains("NumberOfComponents=\"3\""));
    CHECK(a.values.size() == 5 * e.components);
  }
  // Values survive exactly (shortest round-trip form).
  const Array r = data_array(xml, "radius"), v = data_array(xml, "velocity"), p = data_array(xml, "Points");
  for (std::size_t i = 0; i < 5; ++i) {
    CHECK(std::strtod(r.values[i].c_str(), nullptr) == ps.radius[i]);
    CHECK(std::strtod(v.values[3 * i + 2].c_str(), nullptr) == 1.0 / 3.0);
    CHECK(std::strtod(p.values[3 * i + 0].c_str(), nullptr) == ps.x[i]);
    CHECK(std::strtod(p.values[3 * i + 2].c_str(), nullptr) == ps.z[i]);
  }
  const Array mag = data_array(xml, "rotation_magnitude"), kind = data_array(xml, "kind"), ids = data_array(xml, "id"),
              bi = data_array(xml, "bonds_intact"), off = data_array(xml, "offsets");
  for (std::size_t i = 0; i < 5; ++i) {
    CHECK(mag.values[i] == "5");
    CHECK(kind.values[i] == std::to_string(ps.group[i]));
    CHECK(ids.values[i] == std::to_string(ps.id[i]));
    CHECK(bi.values[i] == std::to_string(f.bonds_intact[i]));
    CHECK(off.values[i] == std::to_string(i + 1));
  }

  SECTION("without fields bonds_intact is all zeros") {
    write_vtp(path.string(), ps, {});
    const Array z = data_array(slurp(path), "bonds_intact");
    CHECK(z.values == std::vector<std::string>(5, "0"));
  }
  SECTION("a bonds_intact of the wrong size is rejected") {
    SnapshotFields bad;
    bad.bonds_intact.assign(4, 1);
    CHECK_THROWS_AS(write_vtp(path.string(), ps, bad), std::invalid_argument);
  }
  SECTION("an unwritable path throws naming it") {
    CHECK_THROWS_WITH(write_vtp("/nonexistent_dir/x.vtp", ps, f), Contains("/nonexistent_dir/x.vtp"));
  }
}

TEST_CASE("write_vtp: an empty store and a 20k-particle snapshot", "[unit][output]") {
  core::Simulation empty;
  const std::string xml0 = vtp_text(empty.particles());
  CHECK_THAT(xml0, Contains("NumberOfPoints=\"0\""));
  CHECK(data_array(xml0, "radius").values.empty());

  core::Simulation sim;
  std::vector<core::ParticleSpec> specs;
  const int side = 28;  // 21952 particles
  for (int k = 0; k < side * side * side; ++k)
    specs.push_back(ball(0.0021 * (k % side), 0.0021 * ((k / side) % side), 0.0021 * (k / (side * side)),
                         1e-3 * (1 + 0.01 * (k % 7)), static_cast<std::uint8_t>(k % 2)));
  sim.add_particles(specs);
  auto& ps = sim.particles();
  for (std::size_t i = 0; i < ps.size(); ++i) {  // full-precision values: the worst case for ASCII
    const Real t = static_cast<Real>(i);
    ps.x[i] += 1e-5 * std::sin(t);
    ps.vx[i] = 1e-3 * std::sin(1.1 * t);
    ps.vy[i] = 1e-3 * std::cos(1.3 * t);
    ps.vz[i] = -1e-2 * std::sin(0.7 * t);
    ps.rot_x[i] = std::sin(0.3 * t);
    ps.rot_y[i] = std::cos(0.9 * t);
    ps.rot_z[i] = 1e-4 * t;
  }
  const fs::path path = work_dir() / "big.vtp";
  const auto t0 = std::chrono::steady_clock::now();
  write_vtp(path.string(), sim.particles(), {});
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  WARN("write_vtp of " << specs.size() << " particles: " << seconds << " s, " << fs::file_size(path) << " bytes");
  CHECK(seconds < 5.0);  // ~0.03 s at -O2; generous for sanitizer builds
  const std::string xml = slurp(path);
  CHECK_THAT(xml, Contains("NumberOfPoints=\"" + std::to_string(specs.size()) + "\""));
  CHECK(data_array(xml, "Points").values.size() == 3 * specs.size());
}

TEST_CASE("PvdIndex: add rewrites the collection; load_existing round-trips it", "[unit][output]") {
  const fs::path dir = work_dir() / "pvd";
  fs::create_directories(dir);
  const std::string path = (dir / "snapshots.pvd").string();
  {
    PvdIndex idx(path);
    idx.load_existing();  // no file yet: no entries
    CHECK(idx.entries().empty());
    idx.add(0.0, "snapshots/snap_000000.vtp");
    idx.add(0.1, "snapshots/snap_000100.vtp");
    idx.add(1.0 / 3.0, "snapshots/a&b <\"x\">.vtp");
    CHECK(no_temp_files(dir));
    const std::string xml = slurp(path);
    CHECK_THAT(xml, Contains("<VTKFile type=\"Collection\"") && Contains("timestep=\"0.1\"") &&
                        Contains("file=\"snapshots/a&amp;b &lt;&quot;x&quot;&gt;.vtp\""));
    CHECK(count(xml, "<DataSet") == 3);
  }
  PvdIndex resumed(path);
  resumed.load_existing();
  REQUIRE(resumed.entries().size() == 3);
  CHECK(resumed.entries()[0].time == 0.0);
  CHECK(resumed.entries()[1].time == 0.1);
  CHECK(resumed.entries()[2].time == 1.0 / 3.0);
  CHECK(resumed.entries()[1].file == "snapshots/snap_000100.vtp");
  CHECK(resumed.entries()[2].file == "snapshots/a&b <\"x\">.vtp");
  resumed.add(0.5, "snapshots/snap_000200.vtp");   // appends
  resumed.add(0.15, "snapshots/snap_000100.vtp");  // same file: replaced in place
  PvdIndex again(path);
  again.load_existing();
  REQUIRE(again.entries().size() == 4);
  CHECK(again.entries()[1].time == 0.15);
  CHECK(again.entries()[3].file == "snapshots/snap_000200.vtp");

  std::ofstream(dir / "bad.pvd") << "not a pvd\n";
  PvdIndex bad((dir / "bad.pvd").string());
  CHECK_THROWS_WITH(bad.load_existing(), Contains("bad.pvd"));
}

TEST_CASE("JsonObject: ordered keys, escaping, round-trip doubles, null for non-finite", "[unit][output]") {
  JsonObject j;
  j.add("name", "a\"b\\c\nd\te\x01/é");
  j.add("pi", 3.141592653589793);
  j.add("tenth", 0.1);
  j.add("third", 1.0 / 3.0);
  j.add("tiny", 4.9406564584124654e-324);
  j.add("nan", std::numeric_limits<double>::quiet_NaN());
  j.add("inf", -std::numeric_limits<double>::infinity());
  j.add("i64", std::numeric_limits<std::int64_t>::min());
  j.add("u64", std::numeric_limits<std::uint64_t>::max());
  j.add("int", 42);
  j.add("size", std::size_t{7});
  j.add("ok", true);
  j.add("s", std::string("text"));
  JsonObject inner;
  inner.add("x", 1.5);
  j.add("nested", inner);
  j.add("empty", JsonObject{});
  j.add("pi", 2.5);  // replaced in place, keeps its position
  const std::string s = j.str();
  CHECK_THAT(s, Contains(R"("name": "a\"b\\c\nd\te\u0001/é")"));
  CHECK_THAT(s, Contains("\"nan\": null") && Contains("\"inf\": null"));
  CHECK_THAT(s, Contains("\"i64\": -9223372036854775808") && Contains("\"u64\": 18446744073709551615"));
  CHECK_THAT(s, Contains("\"int\": 42") && Contains("\"size\": 7") && Contains("\"ok\": true") &&
                    Contains("\"s\": \"text\"") && Contains("\"pi\": 2.5") && Contains("\"empty\": {}"));
  CHECK_THAT(s, Contains("\"nested\": {\n    \"x\": 1.5\n  }"));
  CHECK(count(s, "\"pi\"") == 1);
  CHECK(s.find("\"name\"") < s.find("\"pi\""));
  CHECK(s.find("\"pi\"") < s.find("\"tenth\""));
  CHECK(s.front() == '{');
  CHECK(s.substr(s.size() - 2) == "}\n");
  for (double v : {0.1, 1.0 / 3.0, 4.9406564584124654e-324, 1e300, -2.2250738585072014e-308}) {
    const std::string t = JsonObject::number(v);
    CHECK(std::strtod(t.c_str(), nullptr) == v);
  }
  const auto tenth = s.find("\"tenth\": ") + 9;
  CHECK(std::strtod(s.c_str() + tenth, nullptr) == 0.1);

  const fs::path path = work_dir() / "summary.json";
  write_text_atomic(path.string(), s);
  CHECK(slurp(path) == s);
  CHECK(no_temp_files(work_dir()));
  CHECK_THROWS_WITH(write_text_atomic("/nonexistent_dir/summary.json", s), Contains("/nonexistent_dir/summary.json"));
}

TEST_CASE("shell_quote survives single quotes", "[unit][output]") {
  CHECK(shell_quote("a b") == "'a b'");
  CHECK(shell_quote("it's") == "'it'\\''s'");
}

// ---- issue 16: the output directory as a unit ------------------------------------------------------

namespace {
void put(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary | std::ios::trunc) << text;
}
}  // namespace

TEST_CASE("run directory: a previous run is refused, or moved aside and deleted at commit", "[unit][output][rundir]") {
  const fs::path d = work_dir() / "rundir_prev";
  fs::remove_all(d);
  put(d / "history.csv", "old history");
  put(d / "checkpoint/state.bin", "old state");
  put(d / "notes.txt", "not a run file");
  std::string notes;
  try {
    (void)RunDir::for_new_run(d, false, {}, notes);
    FAIL("no ConfigError");
  } catch (const ConfigError& e) {
    CHECK_THAT(e.what(), Contains("holds a previous run") && Contains("history.csv") && Contains("checkpoint/"));
    CHECK(e.key() == "--out");
  }
  CHECK_FALSE(fs::exists(d / ".triax.lock"));
  CHECK(previous_run(d) == std::vector<std::string>{"history.csv", "checkpoint/"});
  {
    auto dir = RunDir::for_new_run(d, true, {}, notes);  // --overwrite
    CHECK(slurp(d / ".previous/history.csv") == "old history");
    CHECK_FALSE(fs::exists(d / "history.csv"));
    CHECK(slurp(d / "notes.txt") == "not a run file");  // not a run's: stays
    CHECK(fs::exists(d / ".triax.lock"));
    put(d / "history.csv", "new history");
    dir->commit(notes);
    CHECK_FALSE(fs::exists(d / ".previous"));
    CHECK_THAT(notes, Contains("moved aside") && Contains("deleted the replaced run"));
  }
  CHECK_FALSE(fs::exists(d / ".triax.lock"));  // released
  CHECK(slurp(d / "history.csv") == "new history");
}

TEST_CASE("run directory: a failure before the first checkpoint puts the previous run back", "[unit][output][rundir]") {
  const fs::path d = work_dir() / "rundir_back";
  fs::remove_all(d);
  put(d / "summary.json", "old summary");
  put(d / "snapshots/snap_00000.vtp", "old snapshot");
  std::string notes;
  auto dir = RunDir::for_new_run(d, true, {}, notes);
  put(d / "config.toml", "new config");
  put(d / "snapshots/triax.pvd", "new pvd");
  dir->rollback();
  CHECK(slurp(d / "summary.json") == "old summary");
  CHECK(slurp(d / "snapshots/snap_00000.vtp") == "old snapshot");
  CHECK_FALSE(fs::exists(d / "config.toml"));
  CHECK_FALSE(fs::exists(d / "snapshots/triax.pvd"));
  CHECK_FALSE(fs::exists(d / ".previous"));
  CHECK_FALSE(fs::exists(d / ".triax.lock"));
  // a directory created for the run is removed again
  const fs::path e = work_dir() / "rundir_new" / "run";
  auto fresh = RunDir::for_new_run(e, false, {}, notes);
  put(e / "history.csv", "x");
  fresh->rollback();
  CHECK_FALSE(fs::exists(e));
  // a leftover .previous (an --overwrite killed before the first checkpoint) is refused
  put(d / ".previous/history.csv", "moved aside earlier");
  CHECK_THROWS_WITH(RunDir::for_new_run(d, true, {}, notes), Contains(".previous") && Contains("move it back"));
  CHECK(slurp(d / ".previous/history.csv") == "moved aside earlier");
}

TEST_CASE("run directory: the lock refuses a second holder and replaces a stale one", "[unit][output][rundir]") {
  const fs::path d = work_dir() / "rundir_lock";
  fs::remove_all(d);
  fs::create_directories(d);
  std::string notes;
  {
    auto first = RunDir::for_resume(d, notes);
    CHECK(slurp(d / ".triax.lock") == std::to_string(::getpid()) + "\n");
    CHECK_THROWS_WITH(RunDir::for_resume(d, notes), Contains("in use by triax process " + std::to_string(::getpid())));
    CHECK_THROWS_WITH(RunDir::for_new_run(d, true, {}, notes), Contains("in use"));
  }
  CHECK_FALSE(fs::exists(d / ".triax.lock"));
  // a lock file left by a process that ended: nobody holds it
  const pid_t child = ::fork();
  if (child == 0) ::_exit(0);
  ::waitpid(child, nullptr, 0);
  put(d / ".triax.lock", std::to_string(child) + "\n");
  notes.clear();
  auto again = RunDir::for_resume(d, notes);
  CHECK_THAT(notes, Contains("stale lock of process " + std::to_string(child)) && Contains("no longer running"));
}

TEST_CASE("run directory: entries of the wrong kind, a file as --out, and too little free space are refused",
          "[unit][output][rundir]") {
  const fs::path d = work_dir() / "rundir_kind";
  fs::remove_all(d);
  put(d / "checkpoint", "a file");
  CHECK_THROWS_WITH(previous_run(d), Contains(d.string() + "/checkpoint is in the way") && Contains("not a directory"));
  fs::remove(d / "checkpoint");
  fs::create_directories(d / "config.toml");
  CHECK_THROWS_WITH(previous_run(d), Contains("config.toml is in the way") && Contains("is a directory"));
  put(work_dir() / "rundir_file", "x");
  CHECK_THROWS_WITH(check_out_path(work_dir() / "rundir_file", 0, "--out"), Contains("not a directory"));
  CHECK_NOTHROW(check_out_path(work_dir() / "rundir_kind" / "a" / "b", 1e3, "--out"));  // nothing created
  CHECK_FALSE(fs::exists(work_dir() / "rundir_kind" / "a"));
  REQUIRE(free_bytes(work_dir()) > 0);
  CHECK_THROWS_WITH(check_out_path(work_dir() / "rundir_new2", 1e30, "--out"),
                    Contains("--out") && Contains("free on its file system") && Contains("checkpoint needs"));
}

namespace {
bool python_has_matplotlib() {
  const int st = std::system("/usr/bin/python3 -c 'import matplotlib' </dev/null >/dev/null 2>&1");
  return st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0;
}
bool is_png(const fs::path& p) {
  const std::string s = slurp(p);
  return s.size() > 8 && s.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0;
}
const char* const kPlots[] = {"q_vs_strain.png", "volumetric_strain.png", "sigma3.png", "bonds_broken.png"};
}  // namespace

TEST_CASE("run_plots: four PNGs from a synthetic history.csv", "[unit][output][plots]") {
  if (!python_has_matplotlib()) {
    WARN("SKIP: /usr/bin/python3 has no matplotlib");
    return;
  }
  const fs::path dir = work_dir() / "run_a";
  fs::create_directories(dir);
  {
    std::ofstream h(dir / "history.csv");
    h << "step,time,stage,axial_strain,volumetric_strain,deviatoric_stress,sigma1,sigma3_applied,"
         "sigma3_measured,n_bonds_broken\n";
    for (int k = 0; k < 5; ++k) h << k * 100 << ',' << k * 1e-4 << ",confine,0,0,0,1e6,1e6,0.99e6,0\n";
    for (int k = 0; k <= 50; ++k) {
      const double e = 0.002 * k;
      h << 500 + k * 100 << ',' << 5e-4 + k * 1e-4 << ",shear," << e << ',' << 0.004 * std::sin(30 * e) - 0.1 * e << ','
        << 3e6 * (1 - std::exp(-40 * e)) << ',' << 1e6 + 3e6 * (1 - std::exp(-40 * e)) << ",1e6,"
        << 1e6 + 1e4 * std::sin(50 * e) << ',' << 10 * k << '\n';
    }
  }
  std::string msg;
  const bool ok = run_plots(dir.string(), msg);
  INFO(msg);
  REQUIRE(ok);
  for (const char* p : kPlots) {
    INFO(p);
    CHECK(is_png(dir / "plots" / p));
  }

  SECTION("an empty history and a one-row history still give four plots") {
    for (const char* name : {"run_empty", "run_one"}) {
      const fs::path d = work_dir() / name;
      fs::create_directories(d);
      std::ofstream h(d / "history.csv");
      if (std::string(name) == "run_one") h << "step,time,stage,axial_strain\n7,0.1,confine,0\n";
      h.close();
      std::string m;
      INFO(name);
      CHECK(run_plots(d.string(), m));
      INFO(m);
      for (const char* p : kPlots) CHECK(is_png(d / "plots" / p));
    }
  }
  SECTION("--compare draws several runs on one plot") {
    const fs::path out = work_dir() / "cmp" / "q.png";
    const std::string cmd = "/usr/bin/python3 " + shell_quote(TRIAX_PLOT_SCRIPT) + " --compare " +
                            shell_quote(out.string()) + " " + shell_quote("run A=" + dir.string()) + " " +
                            shell_quote("B=" + dir.string()) + " --y sigma3 >/dev/null 2>&1";
    const int st = std::system(cmd.c_str());
    CHECK((st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0));
    CHECK(is_png(out));
  }
}

TEST_CASE("run_plots: a missing history.csv fails with a message", "[unit][output][plots]") {
  if (!python_has_matplotlib()) {
    WARN("SKIP: /usr/bin/python3 has no matplotlib");
    return;
  }
  const fs::path dir = work_dir() / "run_none";
  fs::create_directories(dir);
  std::string msg;
  CHECK_FALSE(run_plots(dir.string(), msg));
  CHECK_THAT(msg, Contains("history.csv"));
}
