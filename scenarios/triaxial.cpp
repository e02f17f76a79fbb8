// The triaxial pipeline's loop (pipeline.hpp): drives the stages, tells the observers, runs the health
// checks and the timestep control on their own interval; owns the file layouts of the saved sample and
// the checkpoint, the output directory, resume and the signals.
#include "triaxial.hpp"

#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "dem/config.hpp"
#include "dem/core/archive.hpp"
#include "dem/core/bond_store.hpp"
#include "dem/core/measure.hpp"
#include "dem/core/scenes.hpp"
#include "dem/core/servo.hpp"
#include "dem/core/simulation.hpp"
#include "dem/membrane/membrane.hpp"
#include "analysis.hpp"
#include "output.hpp"
#include "pipeline.hpp"
#include "run_dir.hpp"
#include "run_state.hpp"

namespace dem::scenarios {
namespace {

namespace fs = std::filesystem;
using core::ArchiveError;
using core::BondStore;
using core::InArchive;
using core::NumericalError;
using core::OutArchive;
using core::Simulation;
using dem::Real;
using membrane::Membrane;

constexpr std::string_view kSampleMagic = "TRXSAMP1";
constexpr std::string_view kCheckpointMagic = "TRXCKPT1";
constexpr std::uint32_t kSampleVersion = 2;      // 2: named, typed, versioned sections (core/archive.hpp)
constexpr std::uint32_t kCheckpointVersion = 3;  // 2: RunState::gen; 3: named, typed, versioned sections

std::atomic<int> g_signal{0};
extern "C" void on_signal(int sig) { g_signal.store(sig); }

std::string sample_fingerprint(const Scenario& s) {
  const auto& m = s.sample;
  std::ostringstream os;
  os.precision(17);
  os << "seed=" << s.seed << " diameter=" << m.diameter << " height=" << m.height << " n=" << m.n_particles
     << " porosity=" << m.porosity << " d=" << m.d_min << "," << m.d_max << " density=" << m.density << " kn=" << m.kn
     << " ks=" << m.ks << " friction=" << m.friction << " damping=" << m.damping
     << " consolidation_stress=" << m.consolidation_stress << " max_consolidation_steps=" << m.max_consolidation_steps
     << " platens=" << s.platens.kn << "," << s.platens.ks
     << (m.layers == SampleLayers::complete ? "" : " layers=bottom_up");
  // The generation keys, each group listed unless it has the value of the samples saved before the key
  // existed (the lattice generation of before D16: start_size 0.7, jitter xy, no mixing; generation
  // friction 0.1): such a file has no such field, so it matches only those values, whatever the defaults.
  if (m.start_size != 0.7 || m.jitter != SampleJitter::xy || m.mixing_steps != 0)
    os << " start_size=" << m.start_size << " jitter=" << (m.jitter == SampleJitter::xyz ? "xyz" : "xy")
       << " mixing_steps=" << m.mixing_steps;
  if (m.generation_friction != 0.1) os << " generation_friction=" << m.generation_friction;
  // The contact law shapes the generated sample (listed when not the linear default, so that the
  // fingerprints of linear samples stay what they were).
  if (m.contact_law != ContactLawChoice::linear || m.rolling_friction != 0)
    os << " contact_law=" << static_cast<int>(m.contact_law) << " E=" << m.youngs_modulus << " nu=" << m.poisson_ratio
       << " e=" << m.restitution << " mu_r=" << m.rolling_friction << " eta_r=" << m.rolling_damping;
  return os.str();
}

/// The nearest existing ancestor of `p` (itself if it exists).
fs::path existing_ancestor(fs::path p) {
  std::error_code ec;
  p = fs::absolute(p, ec);
  while (!p.empty() && !fs::exists(p, ec) && p != p.parent_path()) p = p.parent_path();
  return p;
}

class TriaxialRun {
 public:
  TriaxialRun(Scenario s, RunOptions o)
      : sc_(std::move(s)),
        opt_(std::move(o)),
        sim_(std::make_unique<Simulation>()),
        bonds_(std::make_unique<BondStore>(*sim_)),
        stages_(make_stages()),
        ctx_{sc_, opt_, *sim_, *bonds_, mem_, st_, rows_, rot0_, profile0_, pvd_times_, clock_, {}, {}} {
    ctx_.write_checkpoint = [this] { write_checkpoint(); };
    ctx_.save_sample = [this] { save_sample(); };
  }

  int start_fresh();
  int resume();

 private:
  Stage& stage(std::int32_t id) const;
  /// The stage after `id` in the pipeline (kDone after the last).
  StageId next_stage(std::int32_t id) const;
  /// Begins stage `id` (and the instant stages from it) without telling the observers (set-up).
  void enter(StageId id);
  /// Ends the current stage and begins the next one that takes steps (or kDone), telling the observers.
  void advance();
  void make_observers(std::unique_ptr<PvdIndex> pvd);
  int main_loop();
  /// Health checks (engine and membrane monitors) and the timestep control, every numerics.check_every
  /// steps: on their own interval, so that no output interval changes the trajectory.
  void check_health_and_timestep();
  int interrupted(int sig);
  bool load_sample();
  void save_sample();
  void check_sample_folder() const;
  int finish();
  void write_checkpoint();
  void load_checkpoint(const std::string& payload);
  void write_summary(const std::string& status, const std::string& message) {
    write_text_atomic(path("summary.json"), summary_text(ctx_, status, message));
  }
  void check_history();
  void validate_restored() const;
  std::string path(const std::string& rel) const { return (fs::path(opt_.out_dir) / rel).string(); }

  Scenario sc_;
  RunOptions opt_;
  std::unique_ptr<Simulation> sim_;
  std::unique_ptr<BondStore> bonds_;
  std::unique_ptr<Membrane> mem_;
  RunState st_;
  std::vector<ShearRow> rows_;
  std::vector<double> rot0_;  // accumulated rotation by id at the start of shear (rotation_shear, the band detector)
  ProfileSpread profile0_;    // the sample's profile at the start of shear (summary)
  std::vector<double> pvd_times_;
  RunClock clock_;
  std::vector<std::unique_ptr<Stage>> stages_;
  RunContext ctx_;
  // Observers, in the order they hear of a step or a stage change: history, snapshots, checkpoints,
  // progress (a checkpoint at a stage change therefore holds that step's row and snapshot).
  std::vector<std::unique_ptr<Observer>> observers_;
  HistoryObserver* history_ = nullptr;
  ProgressObserver* progress_ = nullptr;
  std::unique_ptr<RunDir> dir_;  // the output directory, locked
  std::string final_io_error_;   // the end-of-shear snapshot or checkpoint that could not be written
};

// --- the pipeline ---------------------------------------------------------------------------------

Stage& TriaxialRun::stage(std::int32_t id) const {
  for (const auto& s : stages_)
    if (s->id() == id) return *s;
  throw std::logic_error("no stage " + std::to_string(id));
}

StageId TriaxialRun::next_stage(std::int32_t id) const {
  for (std::size_t k = 0; k + 1 < stages_.size(); ++k)
    if (stages_[k]->id() == id) return stages_[k + 1]->id();
  return kDone;
}

void TriaxialRun::enter(StageId id) {
  for (;;) {
    st_.stage = id, st_.stage_steps = 0;
    Stage& s = stage(id);
    s.begin(ctx_);
    if (!s.instant(ctx_)) return;
    s.end(ctx_);
    id = next_stage(id);
  }
}

void TriaxialRun::advance() {
  Stage* s = &stage(st_.stage);
  for (;;) {
    s->end(ctx_);
    const StageId next = next_stage(s->id());
    for (auto& o : observers_) o->stage_ending(ctx_, *s, next);
    st_.stage = next, st_.stage_steps = 0;
    if (next == kDone) {
      try {  // the shear's results are in memory: summary.json is written even if these fail (finish)
        for (auto& o : observers_) o->stage_begun(ctx_, *s, kDone);
      } catch (const std::exception& e) {
        final_io_error_ = e.what();
      }
      return;
    }
    s = &stage(next);
    s->begin(ctx_);
    if (!s->instant(ctx_)) break;
  }
  for (auto& o : observers_) o->stage_begun(ctx_, *s, s->id());
}

void TriaxialRun::make_observers(std::unique_ptr<PvdIndex> pvd) {
  auto history = std::make_unique<HistoryObserver>(path("history.csv"));
  auto progress = std::make_unique<ProgressObserver>(isatty(fileno(stderr)) != 0);
  history_ = history.get(), progress_ = progress.get();
  observers_.clear();
  observers_.push_back(std::move(history));
  observers_.push_back(std::make_unique<SnapshotObserver>(std::move(pvd)));
  observers_.push_back(std::make_unique<CheckpointObserver>());
  observers_.push_back(std::move(progress));
}

void TriaxialRun::check_health_and_timestep() {
  const double zb = sim_->wall(st_.w_bot).pz;
  // the membrane monitors first: a membrane failure also shows up as an engine overlap, and the
  // membrane diagnosis names the mechanism
  for (const auto& e : mem_->check_health()) {
    if (e.kind == membrane::MonitorEvent::penetration || e.kind == membrane::MonitorEvent::gap)
      throw NumericalError("membrane monitor: " + e.describe());
    ++st_.monitor_warnings;
  }
  core::Simulation::HealthLimits lim;
  const double r0 = 0.5 * sc_.sample.diameter;
  lim.lo = {-4 * r0, -4 * r0, zb - 0.5 * st_.h0};
  lim.hi = {4 * r0, 4 * r0, zb + 1.5 * st_.h0};
  sim_->check_health(lim);
  // the timestep follows the contact stiffness (new contacts): lower it when needed, never raise it
  const double crit = sim_->critical_timestep();
  if (std::isfinite(crit) && sim_->params().dt > sc_.numerics.timestep_safety * crit)
    sim_->set_timestep(sc_.numerics.timestep_safety * crit);
}

int TriaxialRun::interrupted(int sig) {
  write_checkpoint();
  write_summary("interrupted", std::string("signal ") + std::to_string(sig));
  ctx_.end_progress_line();
  std::fprintf(stderr,
               "triax run: interrupted by signal %d at step %llu (stage %s); checkpoint written; continue "
               "with triax run --resume %s\n",
               sig, static_cast<unsigned long long>(sim_->step_count()), stage_name(st_.stage), opt_.out_dir.c_str());
  return kExitInterrupted;
}

int TriaxialRun::main_loop() {
  progress_->restart(ctx_);
  try {
    while (st_.stage != kDone) {
      Stage& s = stage(st_.stage);
      if (s.drives_itself()) {  // generation: the engine's own loop, with the signal, checkpoint and progress
        const bool periodic = sc_.output.checkpoint_every_seconds > 0;
        progress_->stage_begun(ctx_, s, s.id());
        const bool done = s.drive(ctx_, [&] {
          if (g_signal.load()) return false;
          if (periodic && std::chrono::duration<double>(std::chrono::steady_clock::now() - clock_.t_ckpt).count() >=
                              sc_.output.checkpoint_every_seconds)
            write_checkpoint();
          progress_->show(ctx_, s, false);
          return true;
        });
        if (!done) return interrupted(g_signal.load());
        advance();
        progress_->restart(ctx_);
        continue;
      }
      if (const int sig = g_signal.load()) return interrupted(sig);
      const bool timed = st_.stage == kShear;
      const auto t0 = timed ? std::chrono::steady_clock::now() : std::chrono::steady_clock::time_point{};
      const double m0 = timed ? mem_->own_seconds() : 0.0;
      s.control(ctx_);
      sim_->step();
      ++st_.stage_steps;
      for (auto& o : observers_) o->after_step(ctx_, s);
      const bool check = sim_->step_count() % sc_.numerics.check_every == 0;
      if (check) check_health_and_timestep();
      if (s.ended(ctx_, check)) advance();
      if (timed) {
        clock_.shear_step_wall += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        clock_.shear_membrane_wall += mem_->own_seconds() - m0;
        ++clock_.shear_steps_timed;
      }
    }
  } catch (const NumericalError& e) {
    ctx_.end_progress_line();
    try {
      history_->flush();
    } catch (const std::exception&) {
    }
    try {  // the state that failed, for a look in ParaView (not a checkpoint: it is not resumable)
      SnapshotFields f;
      f.bonds_intact = bonds_per_particle(sim_->particles(), *bonds_);
      write_vtp(path("snapshots/failure.vtp"), sim_->particles(), f);
    } catch (const std::exception&) {
    }
    try {
      write_summary("numerical_failure", e.what());
    } catch (const std::exception& w) {
      std::fprintf(stderr, "triax run: %s\n", w.what());
    }
    std::fprintf(stderr,
                 "triax run: numerical failure in stage %s: %s\nThe last good checkpoint is kept in %s; the "
                 "failed state is in %s\n",
                 stage_name(st_.stage), e.what(), path("checkpoint").c_str(), path("snapshots/failure.vtp").c_str());
    return kExitNumerical;
  } catch (const std::exception& e) {  // an I/O error (or bad input found late): say so in summary.json too
    ctx_.end_progress_line();
    try {
      write_summary("failed", e.what());
    } catch (const std::exception& w) {
      std::fprintf(stderr, "triax run: %s\n", w.what());
    }
    throw;
  }
  ctx_.end_progress_line();
  return finish();
}

// --- the sample -----------------------------------------------------------------------------------

/// Loads sample.file into the engine if it exists (before anything is written: every problem with it
/// is bad input, exit 2, with nothing touched). Returns false if the sample is to be generated.
bool TriaxialRun::load_sample() {
  const auto& m = sc_.sample;
  std::error_code ec;
  if (m.file.empty() || !fs::exists(fs::symlink_status(m.file, ec))) return false;
  try {
    const std::string payload = core::read_archive_file(m.file, kSampleMagic, kSampleVersion);
    InArchive ar(payload, m.file);
    std::string fp;
    ar.section("sample", kSampleSectionVersion, [&](core::FieldReader& v) { sample_section_fields(v, fp, st_); });
    if (fp != sample_fingerprint(sc_))
      throw BadInput("sample.file " + m.file + " was made with other sample settings:\n  file:     " + fp +
                     "\n  scenario: " + sample_fingerprint(sc_) +
                     "\n(use another sample.file, or the same [sample] settings and seed)");
    sim_->load_state(ar);
    if (!ar.at_end()) throw ArchiveError(m.file + ": trailing bytes (corrupted)");
    if (st_.w_bot >= sim_->n_walls() || st_.w_top >= sim_->n_walls() || st_.w_cyl >= sim_->n_walls() ||
        sim_->particles().size() != particle_count(m))
      throw ArchiveError(m.file + ": inconsistent sample (corrupted)");
  } catch (const ArchiveError& e) {
    throw BadInput(std::string("sample.file: ") + e.what());
  }
  if (!(std::fabs(st_.h0 - m.height) <= kHeightTolerance * m.height))
    throw BadInput("sample.file " + m.file + ": the saved sample is " + num4(st_.h0 * 1e3) +
                   " mm high, sample.height = " + num4(m.height * 1e3) + " mm: more than " +
                   num4(100 * kHeightTolerance) +
                   " % apart (a sample made before that was checked); use another sample.file");
  clock_.steps_start = sim_->step_count();  // the sample's generation steps were not run by this process
  if (!opt_.quiet) std::fprintf(stderr, "[generate] loaded the sample from %s\n", m.file.c_str());
  return true;
}

/// The folder of the sample file to be written must exist or be creatable and be writable (checked
/// without creating anything; it is created when the sample is saved).
void TriaxialRun::check_sample_folder() const {
  const fs::path file = sc_.sample.file.empty() ? fs::path(path("sample.bin")) : fs::path(sc_.sample.file);
  const fs::path base = existing_ancestor(file.parent_path().empty() ? fs::path(".") : file.parent_path());
  std::error_code ec;
  if (base.empty() || !fs::is_directory(base, ec) || ::access(base.c_str(), W_OK) != 0)
    throw BadInput("sample.file " + file.string() + ": its folder cannot be created or written (" + base.string() +
                   " is not a writable directory)");
}

/// Saves the generated sample to sample.file (or OUT/sample.bin) for later runs.
void TriaxialRun::save_sample() {
  const auto& m = sc_.sample;
  const std::string file = m.file.empty() ? path("sample.bin") : m.file;
  OutArchive ar;
  const std::string fp = sample_fingerprint(sc_);
  ar.section("sample", kSampleSectionVersion, [&](core::FieldWriter& v) { sample_section_fields(v, fp, st_); });
  sim_->save_state(ar);
  try {
    std::error_code ec;
    const fs::path parent = fs::path(file).parent_path();
    if (!parent.empty()) fs::create_directories(parent, ec);
    if (ec) throw IoError("sample.file " + file + ": cannot create its folder: " + ec.message());
    core::write_archive_file(file, kSampleMagic, kSampleVersion, ar.bytes());
  } catch (const ArchiveError& e) {
    throw IoError(std::string("sample.file: ") + e.what());
  }
  if (!opt_.quiet)
    std::fprintf(stderr, "[generate] done in %llu steps: height %.2f mm; sample saved to %s\n",
                 static_cast<unsigned long long>(st_.gen_steps), st_.h0 * 1e3, file.c_str());
}

// --- outputs --------------------------------------------------------------------------------------

/// On --resume, before history.csv is cut back to the checkpoint's length: it must be a regular
/// file that starts with the header and has a row boundary there (a forged checkpoint whose length
/// is 1 would otherwise cut it to 1 byte).
void TriaxialRun::check_history() {
  const std::string p = path("history.csv");
  std::error_code ec;
  const fs::file_status fst = fs::status(p, ec);
  if (!fs::exists(fst)) throw BadInput(p + ": missing; the run folder was modified");
  if (!fs::is_regular_file(fst)) throw BadInput(p + ": not a regular file; the run folder was modified");
  const std::uint64_t size = fs::file_size(p, ec);
  if (ec || size < st_.history_bytes)
    throw BadInput(p + ": shorter than the checkpoint says (" + std::to_string(st_.history_bytes) +
                   " bytes); the run folder was modified");
  const std::string header = history_header();
  if (st_.history_bytes < header.size())
    throw BadInput(path("checkpoint/state.bin") + ": says history.csv has " + std::to_string(st_.history_bytes) +
                   " bytes, less than its header (a corrupted or forged checkpoint; refused, history.csv unchanged)");
  std::ifstream in(p, std::ios::binary);
  std::string head(header.size(), '\0');
  char last = 0;
  in.read(head.data(), static_cast<std::streamsize>(head.size()));
  in.seekg(static_cast<std::streamoff>(st_.history_bytes - 1));
  in.get(last);
  if (!in || head != header || last != '\n')
    throw BadInput(p + ": does not match the checkpoint (no history.csv header, or no row ends at byte " +
                   std::to_string(st_.history_bytes) + "); the run folder was modified or the checkpoint forged");
}

void TriaxialRun::write_checkpoint() {
  st_.history_bytes = history_->flush();
  const auto now = std::chrono::steady_clock::now();
  OutArchive ar;
  const std::string cfg = to_toml(sc_);
  RunState s = st_;
  s.wall_seconds += std::chrono::duration<double>(now - clock_.t_start).count();
  s.steps_timed += sim_->step_count() - clock_.steps_start;
  const bool has_mem = mem_ != nullptr;
  ar.section("run", kRunSectionVersion, [&](core::FieldWriter& v) {
    run_section_fields(v, cfg, s, rows_, pvd_times_, rot0_, profile0_, has_mem);
  });
  sim_->save_state(ar);
  bonds_->save_state(ar);
  if (mem_) mem_->save_state(ar);
  try {
    core::write_archive_file(path("checkpoint/state.bin"), kCheckpointMagic, kCheckpointVersion, ar.bytes());
  } catch (const ArchiveError& e) {
    throw IoError(std::string("checkpoint: ") + e.what());
  }
  clock_.t_ckpt = std::chrono::steady_clock::now();
}

void TriaxialRun::load_checkpoint(const std::string& payload) {
  const std::string origin = path("checkpoint/state.bin");
  InArchive ar(payload, origin);
  std::string cfg;
  bool has_mem = false;
  ar.section("run", kRunSectionVersion, [&](core::FieldReader& v) {
    run_section_fields(v, cfg, st_, rows_, pvd_times_, rot0_, profile0_, has_mem);
  });
  // Compared by value, key by key: a checkpoint written before a key existed has it at its default.
  Scenario saved;
  try {
    saved = parse_scenario(cfg, origin + " (the configuration it was written for)");
  } catch (const ConfigError& e) {
    throw ArchiveError(origin +
                       ": this version cannot read the configuration the checkpoint was written for: " + e.what());
  }
  if (const auto diff = scenario_differences(saved, sc_); !diff.empty()) {
    std::string list;
    for (std::size_t k = 0; k < diff.size() && k < 5; ++k) list += "\n  " + diff[k] + " (checkpoint vs config.toml)";
    if (diff.size() > 5) list += "\n  ... and " + std::to_string(diff.size() - 5) + " more";
    throw ArchiveError(origin + ": the checkpoint was written for another configuration than " + path("config.toml") +
                       " (was the file edited?):" + list);
  }
  sim_->load_state(ar);
  bonds_->load_state(ar);
  if (has_mem) mem_ = Membrane::restore(*sim_, *bonds_, ar);
  if (!ar.at_end()) throw ArchiveError(origin + ": trailing bytes (corrupted)");
  if (st_.stage < kGenerate || st_.stage > kDone || (st_.stage >= kConfine && !mem_))
    throw ArchiveError(origin + ": inconsistent run state (corrupted)");
}

/// A checkpoint whose checksum matches may still be forged or written by a faulty machine: every value
/// the run continues from must be finite, in range and consistent (a NaN height would never reach the
/// target strain, a history length of 1 would cut history.csv to one byte).
void TriaxialRun::validate_restored() const {
  const std::string origin = path("checkpoint/state.bin");
  auto bad = [&](const std::string& what) {
    throw BadInput("--resume: " + origin + ": " + what +
                   " (a corrupted or forged checkpoint: refused although its checksum matches; nothing was changed)");
  };
  auto finite = [](double v) { return std::isfinite(v); };
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  const auto& ps = sim_->particles();
  const std::size_t n = ps.size(), nw = sim_->n_walls();
  const double dt = sim_->params().dt;
  if (!positive(dt)) bad("timestep dt = " + fmt(dt));
  if (!finite(sim_->time()) || sim_->time() < 0) bad("simulated time = " + fmt(sim_->time()));
  for (std::size_t i = 0; i < n; ++i) {
    const bool ok = finite(ps.x[i]) && finite(ps.y[i]) && finite(ps.z[i]) && finite(ps.vx[i]) && finite(ps.vy[i]) &&
                    finite(ps.vz[i]) && finite(ps.wx[i]) && finite(ps.wy[i]) && finite(ps.wz[i]) &&
                    positive(ps.radius[i]) && positive(ps.mass[i]) && finite(ps.inv_mass[i]) && ps.inv_mass[i] >= 0 &&
                    finite(ps.inv_inertia[i]) && ps.inv_inertia[i] >= 0;
    if (!ok)
      bad("particle id " + std::to_string(ps.id[i]) + ": a non-finite position or velocity, or a radius or mass <= 0");
  }
  for (std::size_t w = 0; w < nw; ++w) {
    const auto& g = sim_->wall(w);
    if (!finite(g.px) || !finite(g.py) || !finite(g.pz) || !finite(g.vx) || !finite(g.vy) || !finite(g.vz) ||
        !finite(g.radius))
      bad("wall " + std::to_string(w) + ": a non-finite position or velocity");
  }
  const RunState& r = st_;
  if (r.w_bot >= nw || r.w_top >= nw || r.w_cyl >= nw || r.w_bot == r.w_top) bad("platen wall indices");
  const std::uint64_t steps = sim_->step_count();
  if (!finite(r.wall_seconds) || r.wall_seconds < 0 || r.steps_timed > steps || r.gen_steps > steps ||
      r.steps_confine > steps || r.steps_hold > steps || r.stage_steps > steps)
    bad("step counters or timing");
  if (r.stage == kGenerate) {
    const auto& g = r.gen;
    using G = core::CylinderSampleState;
    const bool ok = g.phase >= G::growth && g.phase <= G::done && g.growth_done >= 0 && g.growth_done <= 50 &&
                    g.growth_steps >= 0 && g.growth_steps <= 400 && g.settled >= 0 && g.settled <= 200 &&
                    g.consolidation_steps <= sc_.sample.max_consolidation_steps && g.relaxation_steps <= 200 &&
                    g.step0 <= steps && finite(g.v_prev[0]) && finite(g.v_prev[1]) && finite(g.sig_top) &&
                    finite(g.sig_bot) && g.out.bottom == r.w_bot && g.out.top == r.w_top && g.out.cylinder == r.w_cyl &&
                    !mem_ && n == particle_count(sc_.sample);
    if (!ok) bad("generation state");
    return;
  }
  const double p0 = sc_.sample.consolidation_stress, p = sc_.loading.confining_pressure;
  if (!positive(r.h0)) bad("sample height h0 = " + fmt(r.h0));
  if (!finite(r.p_applied) || r.p_applied < std::min(p0, p) * (1 - 1e-12) ||
      r.p_applied > std::max(p0, p) * (1 + 1e-12))
    bad("applied pressure " + fmt(r.p_applied) + " Pa");
  if (!finite(r.servo_v) || std::fabs(r.servo_v) > 0.1 * (1 + 1e-12)) bad("servo velocity " + fmt(r.servo_v) + " m/s");
  if (r.n_sample + r.n_membrane != n || r.n_membrane != mem_->n_balls()) bad("particle counts");
  if ((r.stage == kConfine && r.stage_steps > sc_.loading.confine_ramp_steps) ||
      (r.stage == kHold && r.stage_steps > sc_.loading.max_hold_steps + sc_.numerics.check_every))
    bad("steps of stage " + std::string(stage_name(r.stage)));
  if ((r.stage == kShear || r.stage == kDone) &&
      (!positive(r.h_s) || !positive(r.v_s) || !positive(r.v_s_inner) || !positive(r.dt_shear) ||
       !finite(r.next_snapshot) || r.next_snapshot < 0))
    bad("shear reference (height h_s = " + fmt(r.h_s) + " m, volume, dt or snapshot strain)");
  const std::uint64_t nb = bonds_->size();
  if (r.bonds_initial > nb || r.bonds_broken_confine > r.bonds_initial ||
      r.broken_tension + r.broken_shear > r.bonds_initial || r.log_seen > bonds_->breakage_log().size())
    bad("bond counters");
  if (r.n_snapshots != pvd_times_.size()) bad("snapshot count");
  for (const double t : pvd_times_)
    if (!finite(t)) bad("snapshot times");
  if (rows_.size() > steps / sc_.output.history_every + 2) bad("shear rows");
  for (const auto& row : rows_)
    if (!finite(row.ea) || !finite(row.ev) || !finite(row.q) || !finite(row.s3m)) bad("shear rows");
}

int TriaxialRun::finish() {
  std::string problem = final_io_error_;
  try {
    history_->flush();
  } catch (const std::exception& e) {
    problem += (problem.empty() ? "" : "; ") + std::string(e.what());
  }
  const std::string message = problem.empty() ? "" : "the shear finished, but: " + problem;
  std::string text;
  try {
    text = summary_text(ctx_, "completed", message);
    write_text_atomic(path("summary.json"), text);
  } catch (const std::exception& e) {
    ctx_.end_progress_line();
    std::fprintf(stderr, "triax run: the shear finished, but %s could not be written: %s%s%s\nIts contents:\n%s",
                 path("summary.json").c_str(), e.what(), problem.empty() ? "" : "; also: ", problem.c_str(),
                 text.c_str());
    return kExitBadInput;
  }
  {  // say so when sigma3 left the paper's 5 % band (also summary.json: sigma3_within_5pct)
    const Sigma3Deviations d = sigma3_deviations(rows_, sc_.loading.confining_pressure);
    if (!d.within_5pct())
      std::fprintf(stderr,
                   "[warning] sigma3 left the 5 %% band of p during shear: max |sigma3 - p| / p = %.1f %% (measurement "
                   "spheres), %.1f %% (membrane contact traction); summary.json: sigma3_within_5pct = false (the whole "
                   "sample's (sxx + syy) / 2: %.1f %%)\n",
                   100 * d.spheres, 100 * d.contact, 100 * d.sample);
  }
  std::string msg;
  const bool plotted = problem.empty() && opt_.plots && run_plots(opt_.out_dir, msg);
  if (!opt_.quiet) {
    const double wall =
        st_.wall_seconds + std::chrono::duration<double>(std::chrono::steady_clock::now() - clock_.t_start).count();
    std::fprintf(stderr, "[done] %llu steps, %.1f s wall; outputs in %s (history.csv, summary.json, snapshots/%s)\n",
                 static_cast<unsigned long long>(sim_->step_count()), wall, opt_.out_dir.c_str(),
                 plotted ? ", plots/" : "");
    if (!plotted && opt_.plots && problem.empty()) std::fprintf(stderr, "[done] %s\n", msg.c_str());
  }
  if (!problem.empty()) {
    std::fprintf(stderr, "triax run: the shear finished and %s was written, but: %s\n", path("summary.json").c_str(),
                 problem.c_str());
    return kExitBadInput;
  }
  return kExitOk;
}

void note(const std::string& notes, bool quiet) {
  if (quiet || notes.empty()) return;
  std::istringstream in(notes);
  for (std::string line; std::getline(in, line);) std::fprintf(stderr, "[out] %s\n", line.c_str());
}

int TriaxialRun::start_fresh() {
  // 1. Everything that can be checked without touching the output directory.
  if (!sc_.membrane.enabled)
    throw BadInput(
        "membrane.enabled = false: a rigid-wall triaxial test is not implemented; the pipeline needs the "
        "membrane (allowed: true)");
  const Derived d = check_feasible(sc_);
  check_out_path(opt_.out_dir, d.checkpoint_bytes, "--out");
  const bool loaded = load_sample();
  if (!loaded) check_sample_folder();
  // 2. The directory: locked; a previous run refused, or moved aside with --overwrite.
  std::string notes;
  const fs::path keep = loaded ? fs::path(sc_.sample.file) : fs::path();
  dir_ = RunDir::for_new_run(opt_.out_dir, opt_.overwrite, keep, notes);
  note(notes, opt_.quiet);
  // 3. Up to the first checkpoint, any failure puts the directory back as it was.
  try {
    fs::create_directories(path("checkpoint"));
    fs::create_directories(path("snapshots"));
    fs::create_directories(path("plots"));
    write_text_atomic(path("config.toml"), to_toml(sc_));
    make_observers(std::make_unique<PvdIndex>(path("snapshots/triax.pvd")));
    history_->open(false, 0);
    clock_.t_start = std::chrono::steady_clock::now();
    enter(loaded ? kAssemble : kGenerate);
    write_checkpoint();
  } catch (...) {
    if (history_) history_->close();
    dir_->rollback();
    if (!opt_.quiet)
      std::fprintf(stderr, "[out] %s left as it was (the run failed before its first checkpoint)\n",
                   opt_.out_dir.c_str());
    throw;
  }
  notes.clear();
  dir_->commit(notes);
  note(notes, opt_.quiet);
  return main_loop();
}

int TriaxialRun::resume() {
  std::string notes;
  dir_ = RunDir::for_resume(opt_.out_dir, notes);
  note(notes, opt_.quiet);
  const std::string ck = path("checkpoint/state.bin");
  std::error_code ec;
  if (!fs::exists(fs::symlink_status(ck, ec)))
    throw BadInput("--resume " + opt_.out_dir + ": no checkpoint (" + ck +
                   "), so nothing to resume; nothing was "
                   "changed. A new run into this folder: triax run ... --out " +
                   opt_.out_dir + " --overwrite");
  std::string payload;
  try {
    payload = core::read_archive_file(ck, kCheckpointMagic, kCheckpointVersion);
    load_checkpoint(payload);
  } catch (const ArchiveError& e) {
    throw BadInput(std::string("--resume: ") + e.what());
  }
  payload = std::string();
  validate_restored();
  if (st_.stage == kDone)
    throw BadInput("--resume " + opt_.out_dir +
                   ": the run is finished (its checkpoint is at the end of the shear), "
                   "so nothing to resume; nothing was changed (summary.json and history.csv are as they were)");
  check_history();
  if (st_.stage == kGenerate) check_sample_folder();
  check_out_path(opt_.out_dir, static_cast<double>(fs::file_size(ck, ec)), "--resume");
  notes.clear();
  dir_->commit(notes);  // a run moved aside by an --overwrite that was killed after this run's checkpoint
  note(notes, opt_.quiet);
  auto pvd = std::make_unique<PvdIndex>(path("snapshots/triax.pvd"));
  for (std::size_t k = 0; k < pvd_times_.size(); ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "snap_%05zu.vtp", k);
    pvd->add(pvd_times_[k], name);
  }
  make_observers(std::move(pvd));
  check_history();
  history_->open(true, st_.history_bytes);
  clock_.t_start = clock_.t_ckpt = std::chrono::steady_clock::now();
  clock_.steps_start = sim_->step_count();
  if (!opt_.quiet)
    std::fprintf(stderr, "[resume] stage %s, step %llu\n", stage_name(st_.stage),
                 static_cast<unsigned long long>(sim_->step_count()));
  return main_loop();
}

int guarded(const std::function<int()>& body) {
  g_signal.store(0);
  auto old_int = std::signal(SIGINT, on_signal);
  auto old_term = std::signal(SIGTERM, on_signal);
  int rc = kExitOk;
  try {
    rc = body();
  } catch (const BadInput& e) {
    std::fprintf(stderr, "triax run: %s\n", e.what());
    rc = kExitBadInput;
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "triax run: %s\n", e.what());
    rc = kExitBadInput;
  } catch (const core::InvalidInput& e) {
    std::fprintf(stderr, "triax run: invalid input: %s\n", e.what());
    rc = kExitBadInput;
  } catch (const NumericalError& e) {
    std::fprintf(stderr, "triax run: numerical failure during set-up: %s\n", e.what());
    rc = kExitNumerical;
  } catch (const ArchiveError& e) {
    std::fprintf(stderr, "triax run: %s\n", e.what());
    rc = kExitBadInput;
  } catch (const IoError& e) {
    std::fprintf(stderr, "triax run: I/O error: %s\n", e.what());
    rc = kExitBadInput;
  } catch (const fs::filesystem_error& e) {
    std::fprintf(stderr, "triax run: I/O error: %s\n", e.what());
    rc = kExitBadInput;
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr,
                 "triax run: out of memory (see the estimate of triax check; fewer or larger spheres, or a "
                 "smaller sample)\n");
    rc = kExitBadInput;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "triax run: unexpected failure: %s\n", e.what());
    rc = kExitNumerical;
  }
  std::signal(SIGINT, old_int);
  std::signal(SIGTERM, old_term);
  return rc;
}

}  // namespace

int run_triaxial(const Scenario& s, const RunOptions& opt) {
  return guarded([&] {
    TriaxialRun r(s, opt);
    return r.start_fresh();
  });
}

int resume_triaxial(const std::string& dir, RunOptions opt) {
  opt.out_dir = dir;
  return guarded([&] {
    Scenario s;
    try {
      s = load_scenario((fs::path(dir) / "config.toml").string());
      (void)check_feasible(s);
    } catch (const ConfigError& e) {
      throw BadInput(std::string("--resume ") + dir + ": " + e.what());
    }
    TriaxialRun r(s, opt);
    return r.resume();
  });
}

}  // namespace dem::scenarios
