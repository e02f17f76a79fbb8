// triax: the TriaxDEM command-line front end.
#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <system_error>
#include <thread>
#include <algorithm>
#include <tbb/global_control.h>
#include <vector>
#include "config.hpp"
#include "dem/config.hpp"
#include "dem/kernels/simd.hpp"
#include "demo.hpp"
#include "triaxial.hpp"

namespace {

namespace fs = std::filesystem;
using dem::scenarios::ConfigError;
using dem::scenarios::Scenario;

constexpr const char* kFooter =
    "Scenario files are TOML, SI units, compression positive. Every key, its default, unit and allowed\n"
    "range are listed by triax keys (the text of scenarios/reference.toml); a missing key keeps its\n"
    "default (an empty file is the reference test), unknown keys are errors. Override any key with\n"
    "--set section.key=value, e.g.\n"
    "  triax run --set loading.confining_pressure=4e6 --set bonds.enabled=false\n"
    "Outputs in --out DIR: config.toml, history.csv, summary.json, snapshots/ (ParaView: open\n"
    "snapshots/triax.pvd), plots/, checkpoint/ (continue with triax run --resume DIR), sample.bin.\n"
    "A DIR holding a previous run is refused unless --overwrite (the old run is moved to DIR/.previous and\n"
    "deleted at the new run's first checkpoint); a DIR in use by another triax process (DIR/.triax.lock)\n"
    "is refused; --resume needs a checkpoint and refuses a finished run.\n"
    "Exit codes: 0 success; 2 bad input (scenario, --set, command line, saved sample or checkpoint);\n"
    "3 numerical failure (diagnosis: step, particle or row, quantity; the last good checkpoint is kept);\n"
    "130 interrupted (SIGINT/SIGTERM; a checkpoint is written first).\n";

/// The presets (README "Fast preset"): density scaling f during confinement and shear (dt x sqrt(f),
/// docs/model.md §4.8), with the step-counted ramps and the hold cap shortened by sqrt(f) so that their
/// physical durations stay those of the reference (100,000, 50,000 and 200,000 steps). fast: f = 100,
/// for previews and set-up; medium: f = 10, a fifth of the fast preset's error on the 1 MPa peak and the
/// reference's failure zone, at 0.31 of the reference's steps (docs/membrane_fidelity.md).
const std::vector<std::string>& preset_overrides(const std::string& preset) {
  static const std::vector<std::string> fast = {"numerics.density_scaling=100", "loading.ramp_steps=10000",
                                                "loading.confine_ramp_steps=5000", "loading.max_hold_steps=20000"};
  static const std::vector<std::string> medium = {"numerics.density_scaling=10", "loading.ramp_steps=31623",
                                                  "loading.confine_ramp_steps=15811", "loading.max_hold_steps=63246"};
  static const std::vector<std::string> none;
  return preset == "fast" ? fast : preset == "medium" ? medium : none;
}

/// The scenario file (or the built-in reference scenario), then the preset, then every --set in order,
/// then validation, then the derived quantities (scene sizes, memory) against their limits.
Scenario resolve(const std::string& file, const std::vector<std::string>& sets, dem::scenarios::Derived& derived,
                 const std::string& preset = "reference") {
  Scenario s = file.empty() ? Scenario{} : dem::scenarios::load_scenario(file);
  for (const auto& a : preset_overrides(preset)) dem::scenarios::apply_override(s, a);
  for (const auto& a : sets) dem::scenarios::apply_override(s, a);
  dem::scenarios::validate(s);
  derived = dem::scenarios::check_feasible(s);
  return s;
}

/// The --out rules (nothing is created here): not empty, not ".", ".." or a path that is the current
/// directory or one of its parents (a run would mix into it), and the default out/<name> inside out/.
void check_out_name(const std::string& dir, bool given) {
  if (given && dir.empty())
    throw ConfigError("--out \"\": an empty directory name (give a directory, or leave --out out for out/<name>)",
                      "--out");
  const fs::path p = fs::path(dir).lexically_normal();
  std::string last = p.filename().string();
  if (last.empty()) last = p.parent_path().filename().string();  // "a/b/" -> "b"
  if (p.empty() || last == "." || last == ".." || p == p.root_path())
    throw ConfigError("--out " + dir + ": names no directory of its own (., .. or /); give the run a directory",
                      "--out");
  std::error_code ec;
  const fs::path abs = fs::weakly_canonical(fs::absolute(p, ec), ec), cwd = fs::current_path(ec);
  if (!ec) {
    const auto m = std::mismatch(abs.begin(), abs.end(), cwd.begin(), cwd.end());
    if (m.first == abs.end())  // abs is cwd or one of its parents
      throw ConfigError("--out " + dir +
                            ": is the current directory or one of its parents; give the run a "
                            "directory of its own",
                        "--out");
  }
  if (!given && fs::path(dir).lexically_normal().parent_path() != fs::path("out"))
    throw ConfigError("name: the default output directory " + dir + " is not inside out/", "name");
}

}  // namespace

int main(int argc, char** argv) {
  // A write beyond the file size limit (ulimit -f) then fails with EFBIG and is reported with the path
  // (exit 2) instead of killing the process with no message.
  std::signal(SIGXFSZ, SIG_IGN);
  CLI::App app{"TriaxDEM: DEM triaxial tests with a flexible bonded-particle membrane"};
  app.footer(kFooter);
  app.set_version_flag("--version", std::string("triax ") + DEM_VERSION + " (git " + DEM_GIT_HASH + ", " +
                                        DEM_COMPILER + ", SIMD " + DEM_SIMD_CHOICE + ": " +
                                        dem::kernels::simd_arch_name() + " x" + std::to_string(dem::kernels::kBatch) +
                                        ", " + std::to_string(dem::kernels::kLanes) + " virtual lanes)");
  app.require_subcommand(0, 1);  // none: reported below, after unknown arguments are named
  int threads = 0;
  app.add_option("--threads", threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 1024));

  // triax run
  auto* run = app.add_subcommand("run", "run a triaxial test: generate, bond, install the membrane, confine, shear");
  run->footer(kFooter);
  std::string run_file, out_dir, resume_dir;
  std::vector<std::string> run_sets;
  int run_threads = 0;
  bool quiet = false;
  auto* run_file_opt =
      run->add_option("SCENARIO", run_file,
                      "scenario file (TOML); without one, the built-in reference scenario (the paper's bonded 1 MPa "
                      "test, docs/model.md §5.1) is run with the fast preset");
  auto* out_opt = run->add_option("--out", out_dir, "output directory (default: out/<name>); created if missing");
  auto* run_threads_opt =
      run->add_option("--threads", run_threads, "worker threads, overrides numerics.threads (0 = all cores)")
          ->check(CLI::Range(0, 1024));
  auto* run_set_opt = run->add_option("--set", run_sets,
                                      "override one key: --set section.key=value (repeatable; applied after the "
                                      "file, in order)")
                          ->allow_extra_args(false);
  auto* resume_opt = run->add_option("--resume", resume_dir,
                                     "continue the interrupted run in DIR from its last checkpoint (the scenario "
                                     "is DIR/config.toml)");
  bool overwrite = false;
  auto* overwrite_opt = run->add_flag("--overwrite", overwrite,
                                      "replace a previous run in --out: it is moved to DIR/.previous and deleted once "
                                      "the new run has written its first checkpoint (put back if it fails before)");
  resume_opt->excludes(run_file_opt)->excludes(out_opt)->excludes(run_set_opt)->excludes(overwrite_opt);
  run->add_flag("--quiet", quiet, "no progress output");
  std::string preset;
  run->add_option("--preset", preset,
                  "settings preset applied before --set: 'reference' (the scenario as written), 'fast' (density "
                  "scaling x100, step-counted ramps 10x shorter; error against reference in the README) or "
                  "'medium' (density scaling x10, ramps sqrt(10)x shorter: closer to the reference). "
                  "Default: fast without a scenario file, reference with one")
      ->check(CLI::IsMember({"fast", "medium", "reference"}));
  bool no_plots = false;
  run->add_flag("--no-plots", no_plots, "do not run the plot script at the end");

  // triax check
  auto* check = app.add_subcommand("check",
                                   "validate a scenario (and any --set) without running it; prints the "
                                   "fully resolved configuration");
  check->footer(kFooter);
  std::string check_file;
  std::vector<std::string> check_sets;
  check->add_option("SCENARIO", check_file, "scenario file (TOML)")->required();
  check->add_option("--set", check_sets, "override one key: --set section.key=value (repeatable)")
      ->allow_extra_args(false);
  std::string check_preset = "reference";
  check->add_option("--preset", check_preset, "settings preset applied before --set, as in triax run")
      ->check(CLI::IsMember({"fast", "medium", "reference"}));

  // triax keys
  auto* keys = app.add_subcommand("keys",
                                  "print the reference scenario: every key with its default, meaning, unit and "
                                  "allowed range (scenarios/reference.toml is this output)");
  keys->footer(kFooter);

  // triax demo
  auto* demo =
      app.add_subcommand("demo", "engine demo: spheres settle in a rigid cylinder, then a platen compresses them");
  dem::scenarios::DemoOptions opt;
  demo->add_option("--n", opt.n_particles, "number of spheres")->check(CLI::Range(1, 10000000));
  demo->add_option("--seed", opt.seed, "random seed");
  demo->add_option("--strain", opt.compress_strain, "axial strain of the compression stage")
      ->check(CLI::Range(0.0, 0.5));
  demo->add_flag("--quiet", opt.quiet, "print only the summary");
  demo->add_option("--threads", threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 1024));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  if (app.get_subcommands().empty()) {
    std::fprintf(stderr, "triax: a subcommand is required (run, check, keys or demo); see triax --help\n");
    return 2;
  }

  if (*keys) {
    std::fputs(dem::scenarios::reference_toml().c_str(), stdout);
    return 0;
  }
  if (*check) {
    try {
      dem::scenarios::Derived d;
      const Scenario s = resolve(check_file, check_sets, d, check_preset);
      std::fputs(dem::scenarios::to_toml(s).c_str(), stdout);
      for (const std::string& n : dem::scenarios::inert_settings(s))
        std::fprintf(stderr, "triax check: note: %s\n", n.c_str());
      std::fprintf(
          stderr, "triax check: %s is valid\ntriax check: derived: %s\n", check_file.c_str(),
          dem::scenarios::describe_derived(
              d, s.numerics.threads > 0 ? s.numerics.threads : static_cast<int>(std::thread::hardware_concurrency()))
              .c_str());
      return 0;
    } catch (const ConfigError& e) {
      std::fprintf(stderr, "triax check: %s\n", e.what());
      return 2;
    }
  }
  if (*run) {
    Scenario s;
    dem::scenarios::Derived derived;
    try {
      if (!resume_dir.empty()) {
        std::error_code ec;
        if (!fs::is_directory(resume_dir, ec))
          throw ConfigError("--resume " + resume_dir + ": no such run directory", "--resume");
        if (!preset.empty()) throw ConfigError("--preset cannot be combined with --resume", "--preset");
      } else {
        if (preset.empty()) preset = run_file.empty() ? "fast" : "reference";
        s = resolve(run_file, run_sets, derived, preset);
        if (run_threads_opt->count() > 0) s.numerics.threads = run_threads;
        const bool given = out_opt->count() > 0;
        if (!given) out_dir = "out/" + s.name;
        check_out_name(out_dir, given);
      }
    } catch (const ConfigError& e) {
      std::fprintf(stderr, "triax run: %s\n", e.what());
      return 2;
    }
    const int nt = run_threads_opt->count() > 0 ? run_threads : (resume_dir.empty() ? s.numerics.threads : 0);
    const int hw = static_cast<int>(std::thread::hardware_concurrency());
    const int used = nt > 0 ? nt : std::max(1, hw);
    tbb::global_control gc_run(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(used));
    dem::scenarios::RunOptions ro;
    ro.out_dir = out_dir, ro.quiet = quiet, ro.threads = used, ro.plots = !no_plots, ro.overwrite = overwrite;
    if (!resume_dir.empty()) return dem::scenarios::resume_triaxial(resume_dir, ro);
    if (!quiet) {
      std::fprintf(stderr, "triax run: scenario %s (preset %s), %d threads, output in %s\n", s.name.c_str(),
                   preset.c_str(), used, out_dir.c_str());
      for (const std::string& n : dem::scenarios::inert_settings(s))
        std::fprintf(stderr, "triax run: note: %s\n", n.c_str());
      if (derived.n_sample + derived.n_membrane >= 1e5 || derived.memory_bytes >= 1e9)
        std::fprintf(stderr, "triax run: a large scene: %s\n", dem::scenarios::describe_derived(derived, used).c_str());
    }
    return dem::scenarios::run_triaxial(s, ro);
  }

  std::unique_ptr<tbb::global_control> gc;
  if (threads > 0)
    gc = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                               static_cast<std::size_t>(threads));
  try {
    if (*demo) return dem::scenarios::run_demo(opt);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "triax: invalid input: %s\n", e.what());
    return 2;
  }
  return 0;
}
