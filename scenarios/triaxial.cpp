// The triaxial pipeline (see triaxial.hpp): stages, control loops, outputs, checkpoints.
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

/// Bad input discovered while running (saved sample, checkpoint): exit 2.
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

enum Stage : std::int32_t { kGenerate = 0, kConfine = 1, kHold = 2, kShear = 3, kDone = 4 };
const char* stage_name(std::int32_t s) {
  static const char* n[] = {"generate", "confine", "hold", "shear", "done"};
  return s >= 0 && s <= 4 ? n[s] : "?";
}

/// Everything of the run beyond the engine objects that must survive a checkpoint (trivially copyable).
struct RunState {
  std::int32_t stage = kGenerate;
  std::uint64_t stage_steps = 0;                   // steps taken in the current stage
  std::uint64_t w_bot = 0, w_top = 0, w_cyl = 0;   // wall indices
  double h0 = 0, h_s = 0, v_s = 0, v_s_inner = 0;  // height after generation; height and volumes at shear start
  double p_applied = 0;
  std::uint64_t bonds_initial = 0, bonds_broken_confine = 0, log_seen = 0, broken_tension = 0, broken_shear = 0;
  double next_snapshot = 0;
  std::uint64_t n_snapshots = 0;
  std::uint64_t history_bytes = 0;  // size of history.csv at the checkpoint
  std::uint64_t n_sample = 0, n_membrane = 0;
  std::uint64_t gen_steps = 0, steps_confine = 0, steps_hold = 0;
  std::uint64_t monitor_warnings = 0;
  double dt_shear = 0;
  double servo_v = 0;             // inward top-platen velocity of the last servo update [m/s]
  double servo_v_bot = 0;         // inward (upward) bottom-platen velocity of the last servo update [m/s]
  double wall_seconds = 0;        // accumulated over the processes of this run (timing only)
  std::uint64_t steps_timed = 0;  // steps run by those processes
  core::CylinderSampleState gen;  // the sample preparation, while stage == kGenerate
};
struct ShearRow {
  double ea, ev, q, s3m, s3c;  // s3c: sigma3 from the membrane's contact traction
};

std::string fmt(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.10g", v);
  return b;
}

/// A number for a message (4 significant digits).
std::string num4(double v) {
  char b[40];
  std::snprintf(b, sizeof b, "%.4g", v);
  return b;
}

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
  // The contact law shapes the generated sample (listed when not the linear default, so that the
  // fingerprints of linear samples stay what they were).
  if (m.contact_law != ContactLawChoice::linear || m.rolling_friction != 0)
    os << " contact_law=" << static_cast<int>(m.contact_law) << " E=" << m.youngs_modulus << " nu=" << m.poisson_ratio
       << " e=" << m.restitution << " mu_r=" << m.rolling_friction << " eta_r=" << m.rolling_damping;
  return os.str();
}

/// The [sample] contact-law keys onto the engine (docs/model.md §4.14, §4.15): Tsuji dashpots when
/// restitution < 1, rolling resistance when rolling_friction > 0.
void apply_contact_law(const Scenario::Sample& m, core::SimParams& p) {
  const bool hertz = m.contact_law == ContactLawChoice::hertz_mindlin;
  p.contact_law = hertz ? core::ContactLawKind::hertz_mindlin : core::ContactLawKind::linear;
  p.hertz_mindlin = {m.youngs_modulus, m.poisson_ratio, m.restitution};
  p.has_viscous = hertz && m.restitution < 1;
  p.rolling = {m.rolling_friction, m.rolling_damping};
}

constexpr const char* kHistoryHeader =
    "step,time,stage,axial_strain,volumetric_strain,deviatoric_stress,sigma1,sigma3_applied,"
    "sigma3_measured,sample_volume,platen_force_top,platen_force_bottom,n_contacts,n_bonds_intact,"
    "n_bonds_broken,coordination_number,porosity,kinetic_energy,unbalanced_force_ratio,dt,sigma1_A0,"
    "deviatoric_stress_measured,sample_volume_inner,n_bonds_broken_tension,n_bonds_broken_shear,"
    "hoop_growth_events,sigma1_measured,sigma3_measured_love,sigma_radial_measured,sigma3_membrane_contact,"
    "force_imbalance,membrane_force_on_sample_z,membrane_axial_force,membrane_axial_force_max,damping_frame_strain_rate\n";

/// The nearest existing ancestor of `p` (itself if it exists).
fs::path existing_ancestor(fs::path p) {
  std::error_code ec;
  p = fs::absolute(p, ec);
  while (!p.empty() && !fs::exists(p, ec) && p != p.parent_path()) p = p.parent_path();
  return p;
}

class TriaxialRun {
 public:
  TriaxialRun(Scenario s, RunOptions o) : sc_(std::move(s)), opt_(std::move(o)) {
    sim_ = std::make_unique<Simulation>();
    bonds_ = std::make_unique<BondStore>(*sim_);
  }
  ~TriaxialRun() {
    if (hist_) std::fclose(hist_);
  }

  int start_fresh();
  int resume();

 private:
  int main_loop();
  core::CylinderSampleSpec sample_spec() const;
  bool load_sample();
  void check_sample_folder() const;
  void begin_generation();
  bool run_generation();
  void end_generation();
  int interrupted(int sig);
  void install_bonds_and_membrane();
  void control();
  void after_step();
  void history_row();
  /// Health checks (engine and membrane monitors), timestep control and the hold's end, every
  /// numerics.check_every steps: on their own interval, so that no output interval changes the
  /// trajectory (history_row and the snapshots only read the state).
  void check_and_control();
  double unbalanced_ratio() const;
  void begin_shear();
  int finish();
  void snapshot(double time_value);
  void write_checkpoint();
  void load_checkpoint(const std::string& payload);
  void write_summary(const std::string& status, const std::string& message);
  std::string summary_text(const std::string& status, const std::string& message);
  void progress(bool force);
  void open_history(bool truncate_to_checkpoint);
  void check_history();
  void validate_restored() const;
  void fail_numerical(const std::string& what);
  double area_ref() const;
  double axial_strain() const;
  membrane::AreaConvention conv() const {
    return sc_.membrane.area_convention == AreaConvention::inner ? membrane::AreaConvention::inner
                                                                 : membrane::AreaConvention::centre;
  }
  std::vector<core::MeasureSphere> spheres() const;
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
  std::FILE* hist_ = nullptr;
  std::unique_ptr<PvdIndex> pvd_;
  std::unique_ptr<RunDir> dir_;  // the output directory, locked
  std::string final_io_error_;   // the end-of-shear snapshot or checkpoint that could not be written
  // timing / progress (not state)
  std::chrono::steady_clock::time_point t_start_ = std::chrono::steady_clock::now(), t_ckpt_ = t_start_,
                                        t_progress_ = t_start_;
  std::chrono::steady_clock::time_point t_loop_ = t_start_;
  std::uint64_t steps_start_ = 0, progress_steps_ = 0, loop_steps_ = 0;
  double last_logged_fraction_ = -1;
  // The membrane's share of a full step during shear, of this process (timing, not state): the
  // wall time of whole loop iterations (control, step, monitors, measurement, output) and of the
  // membrane's own work inside them (Membrane::own_seconds).
  double shear_step_wall_ = 0, shear_membrane_wall_ = 0;
  std::uint64_t shear_steps_timed_ = 0;
  bool tty_ = false;
  bool progress_line_open_ = false;
};

// --- set-up ---------------------------------------------------------------------------------------

core::CylinderSampleSpec TriaxialRun::sample_spec() const {
  const auto& m = sc_.sample;
  core::CylinderSampleSpec spec;
  spec.n_particles = particle_count(m);
  spec.d_min = m.d_min, spec.d_max = m.d_max, spec.radius = 0.5 * m.diameter, spec.porosity = m.porosity;
  spec.density = m.density, spec.k_n = m.kn, spec.k_s = m.ks, spec.mu = m.friction;
  spec.wall_k = sc_.platens.kn;
  spec.target_stress = m.consolidation_stress;
  spec.max_consolidation_steps = m.max_consolidation_steps;
  spec.seed = sc_.seed;
  spec.complete_layers = m.layers == SampleLayers::complete;
  return spec;
}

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
  steps_start_ = sim_->step_count();  // the sample's generation steps were not run by this process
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

void TriaxialRun::begin_generation() {
  const auto& m = sc_.sample;
  const core::CylinderSampleSpec spec = sample_spec();
  if (!opt_.quiet)
    std::fprintf(stderr, "[generate] %zu spheres, d in [%g, %g] mm, radius expansion + servo to %g kPa\n",
                 spec.n_particles, m.d_min * 1e3, m.d_max * 1e3, m.consolidation_stress * 1e-3);
  {
    core::SimParams p = sim_->params();
    p.local_damping = m.damping;
    apply_contact_law(m, p);
    sim_->set_params(p);
  }
  st_.gen = core::begin_cylinder_sample(*sim_, spec);
  st_.w_bot = st_.gen.out.bottom, st_.w_top = st_.gen.out.top, st_.w_cyl = st_.gen.out.cylinder;
  st_.stage = kGenerate;
  st_.stage_steps = 0;
}

/// Runs (or continues) the sample preparation; after every step: the signal flag, the periodic
/// checkpoint and the progress line. Returns false when a signal stopped it (state resumable).
bool TriaxialRun::run_generation() {
  const core::CylinderSampleSpec spec = sample_spec();
  const bool periodic = sc_.output.checkpoint_every_seconds > 0;
  return core::continue_cylinder_sample(*sim_, spec, st_.gen, [&](const core::CylinderSampleState&) {
    if (g_signal.load()) return false;
    if (periodic && std::chrono::duration<double>(std::chrono::steady_clock::now() - t_ckpt_).count() >=
                        sc_.output.checkpoint_every_seconds)
      write_checkpoint();
    progress(false);
    return true;
  });
}

/// The sample is ready: check its height, save it, bond it, install the membrane (stage confine).
void TriaxialRun::end_generation() {
  const auto& m = sc_.sample;
  const core::CylinderSample& cs = st_.gen.out;
  st_.h0 = cs.height, st_.gen_steps = cs.steps;
  if (progress_line_open_) std::fputc('\n', stderr), progress_line_open_ = false;
  if (!(std::fabs(cs.height - m.height) <= kHeightTolerance * m.height)) {
    const auto& ps = sim_->particles();
    double vs = 0;
    for (std::size_t i = 0; i < ps.size(); ++i)
      vs += 4.0 / 3.0 * std::numbers::pi * ps.radius[i] * ps.radius[i] * ps.radius[i];
    const double reached = 1 - vs / (std::numbers::pi * 0.25 * m.diameter * m.diameter * cs.height);
    throw BadInput("generation: the sample packed to a height of " + num4(cs.height * 1e3) +
                   " mm, sample.height = " + num4(m.height * 1e3) + " mm: more than " + num4(100 * kHeightTolerance) +
                   " % apart (the packing reached a porosity of " + num4(reached) +
                   ", sample.porosity = " + num4(m.porosity) +
                   "); set sample.porosity nearer to what the packing reaches, or "
                   "sample.height / sample.n_particles to match. The sample was not saved");
  }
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
                 static_cast<unsigned long long>(cs.steps), cs.height * 1e3, file.c_str());
  install_bonds_and_membrane();
  st_.stage = kConfine;
  st_.stage_steps = 0;
  write_checkpoint();
}

void TriaxialRun::install_bonds_and_membrane() {
  auto& ps = sim_->particles();
  st_.n_sample = ps.size();
  {
    core::SimParams p = sim_->params();
    p.local_damping = sc_.sample.damping;
    p.check_timestep = true;
    sim_->set_params(p);
  }
  if (sc_.bonds.enabled) {
    core::ParallelBondParams bp;
    bp.r_bar = sc_.bonds.radius, bp.k_n_bar = sc_.bonds.kn, bp.k_s_bar = sc_.bonds.ks;
    bp.sigma_c = sc_.bonds.normal_strength, bp.tau_c = sc_.bonds.shear_strength;
    st_.bonds_initial = bonds_->install_parallel_bonds(0, 0, 1e-6, bp);
    if (!opt_.quiet)
      std::fprintf(stderr, "[bond] %llu parallel bonds at the sample contacts\n",
                   static_cast<unsigned long long>(st_.bonds_initial));
  }
  // The platens' shear stiffness and friction from [platens] (the sample was generated on
  // frictionless platens of stiffness platens.kn; until 2026-12-15 ks and friction were ignored).
  // Before the membrane, whose skirts take the platens' stiffness.
  for (const std::size_t w : {st_.w_bot, st_.w_top})
    sim_->set_wall_material(w, sc_.platens.kn, sc_.platens.ks, sc_.platens.friction);
  membrane::MembraneGeometry g;
  g.r_sample = 0.5 * sc_.sample.diameter, g.d_min = sc_.sample.d_min;
  g.bottom_wall = st_.w_bot, g.top_wall = st_.w_top;
  membrane::MembraneParams mp;
  const auto& m = sc_.membrane;
  // The stiffness rule (kn = 0): k_m = 400 p d_m (README "Membrane stiffness rule"); ks = 0: = kn.
  const double k_rule = 400.0 * sc_.loading.confining_pressure * m.diameter_ratio * sc_.sample.d_min;
  mp.diameter_ratio = m.diameter_ratio, mp.extension = m.extension;
  mp.k_n = m.kn > 0 ? m.kn : k_rule;
  mp.k_s = m.ks > 0 ? m.ks : mp.k_n;
  mp.hoop_relief_mode = m.hoop_relief_mode == ReliefMode::rest_length
                            ? membrane::MembraneParams::ReliefMode::rest_length
                            : membrane::MembraneParams::ReliefMode::radius;
  mp.hoop_trigger = m.hoop_trigger == HoopTrigger::force ? membrane::MembraneParams::HoopTrigger::force
                                                         : membrane::MembraneParams::HoopTrigger::gap;
  mp.hoop_force_fraction = m.hoop_force_fraction;
  mp.latex_interrow = m.interrow_bonds == InterrowBonds::latex;
  mp.interrow_compression_ratio = m.interrow_compression_ratio;
  mp.meridional_relief = m.meridional_relief;
  mp.tension_ratio = m.tension_ratio;
  mp.shear_rotation = m.shear_rotation == ShearRotation::exact ? membrane::RingBonds::ShearRotation::exact
                                                               : membrane::RingBonds::ShearRotation::first_order;
  mp.load_overhang = m.load_overhang;
  mp.top_ring_follows_platen = m.top_ring_follows_platen;
  mp.density = m.density, mp.friction = m.friction, mp.vertical_pressure = m.vertical_pressure;
  mp.area_convention = conv();
  mp.hoop_relief = m.hoop_relief, mp.hoop_threshold = m.hoop_threshold, mp.hoop_growth = m.hoop_growth;
  mp.hoop_shrink = m.hoop_shrink, mp.hoop_shrink_threshold = m.hoop_shrink_threshold;
  mp.hoop_shrink_step = m.hoop_shrink_step;
  mem_ = std::make_unique<Membrane>(*sim_, *bonds_, g, mp);
  st_.n_membrane = mem_->n_balls();
  sim_->remove_wall(st_.w_cyl);
  if (sc_.platens.seal) {  // sample spheres (group 0) see the platen faces as planes
    sim_->set_wall_plane_group(st_.w_bot, 0);
    sim_->set_wall_plane_group(st_.w_top, 0);
  }
  // Density scaling (the fast preset): every mass and inertia times f, so dt grows by sqrt(f).
  if (sc_.numerics.density_scaling != 1.0) {
    for (std::size_t i = 0; i < ps.size(); ++i) {
      ps.density[i] *= sc_.numerics.density_scaling;
      ps.update_mass(i);
    }
  }
  st_.p_applied = sc_.sample.consolidation_stress;
  mem_->set_pressure(st_.p_applied);
  // dt from the current contacts and bonds plus the nominal estimate (the membrane balls have no
  // contacts yet), then again once the membrane contacts exist.
  sim_->set_timestep(sc_.numerics.timestep_safety * std::min(sim_->nominal_timestep(6), sim_->critical_timestep()));
  sim_->step();
  const double crit = sim_->critical_timestep();
  sim_->set_timestep(sc_.numerics.timestep_safety * std::min(sim_->nominal_timestep(6), crit));
  if (!opt_.quiet)
    std::fprintf(stderr, "[membrane] %zu x %zu balls (d = %.3f mm), dt = %.3g s%s\n", mem_->grid().rows,
                 mem_->grid().cols, 2e3 * mem_->ball_radius0(), sim_->params().dt,
                 sc_.numerics.density_scaling != 1.0 ? " (density scaled)" : "");
}

double TriaxialRun::area_ref() const {
  const double a = mem_ ? mem_->mean_area(conv()) : 0.0;
  return a > 0 ? a : std::numbers::pi * 0.25 * sc_.sample.diameter * sc_.sample.diameter;
}

double TriaxialRun::axial_strain() const {
  const double h = sim_->wall(st_.w_top).pz - sim_->wall(st_.w_bot).pz;
  return st_.h_s > 0 ? (st_.h_s - h) / st_.h_s : 0.0;
}

std::vector<core::MeasureSphere> TriaxialRun::spheres() const {
  std::vector<core::MeasureSphere> out;
  const std::size_t n = static_cast<std::size_t>(sc_.output.measurement_spheres);
  if (n == 0) return out;
  const double zb = sim_->wall(st_.w_bot).pz, zt = sim_->wall(st_.w_top).pz, h = zt - zb, zm = 0.5 * (zb + zt);
  const double spacing = n == 1 ? 0.0 : h / static_cast<double>(n + 1);
  double r = sc_.output.measurement_radius_ratio * 0.5 * sc_.sample.diameter;
  for (std::size_t k = 0; k < n; ++k) {
    const double zc = zm + (static_cast<double>(k) - 0.5 * static_cast<double>(n - 1)) * spacing;
    r = std::min(r, std::min(zc - zb, zt - zc));  // as large as fits between the platens
  }
  for (std::size_t k = 0; k < n; ++k) {
    const double zc = zm + (static_cast<double>(k) - 0.5 * static_cast<double>(n - 1)) * spacing;
    out.push_back({{0.0, 0.0, zc}, std::max(r, 1e-9)});
  }
  return out;
}

// --- the loop -------------------------------------------------------------------------------------

void TriaxialRun::control() {
  if (st_.stage == kConfine || st_.stage == kHold) {
    const double p = sc_.loading.confining_pressure, p0 = sc_.sample.consolidation_stress;
    const double f = st_.stage == kHold ? 1.0
                                        : std::min(1.0, static_cast<double>(st_.stage_steps + 1) /
                                                            static_cast<double>(sc_.loading.confine_ramp_steps));
    st_.p_applied = p0 + (p - p0) * f;
    mem_->set_pressure(st_.p_applied);
    const double a = area_ref();
    core::ServoParams sp;
    // alpha_s = 0.5 for the sample's closure: with both platens servoed each closes half of it.
    const bool both = sc_.loading.servo_platens == ServoPlatens::both;
    sp.gain_factor = both ? 0.25 : 0.5, sp.v_max = both ? 0.05 : 0.1;
    const double d_mean = 0.5 * (sc_.sample.d_min + sc_.sample.d_max);
    sp.fallback_k = 0.5 * sc_.sample.kn * std::max(1.0, a / (d_mean * d_mean));
    // One servo per platen, each on its own stress (D15: both; the paper: the top only). The wall
    // force is one platen move old (forces are evaluated before the walls move): the servo adds the
    // stress of that move, so it converges monotonically at alpha_s = 0.5 (core/servo.hpp).
    auto servo = [&](std::size_t w, double& v_in) {
      core::ServoPlaten platen(w, sp, /*compensate_lag=*/true, v_in);
      platen.update(*sim_, st_.p_applied, a);
      v_in = platen.velocity();
    };
    servo(st_.w_top, st_.servo_v);
    if (both) servo(st_.w_bot, st_.servo_v_bot);
  } else if (st_.stage == kShear) {
    const double f =
        std::min(1.0, static_cast<double>(st_.stage_steps + 1) / static_cast<double>(sc_.loading.ramp_steps));
    sim_->set_wall_velocity(st_.w_top, {0, 0, -sc_.loading.platen_velocity * f});
  }
  // D13: damping against the axial velocity field the platens impose (linear between them).
  if (sc_.numerics.damping_frame == DampingFrame::affine && st_.stage >= kConfine && st_.stage <= kShear) {
    const auto& wb = sim_->wall(st_.w_bot);
    const auto& wt = sim_->wall(st_.w_top);
    const double h = wt.pz - wb.pz;
    const double dvz = h > 0 ? (wt.vz - wb.vz) / h : 0.0;
    sim_->set_damping_frame(wb.vz - dvz * wb.pz, dvz);
  } else {
    sim_->set_damping_frame(0, 0);
  }
}

void TriaxialRun::begin_shear() {
  st_.stage = kShear;
  st_.stage_steps = 0;
  st_.h_s = sim_->wall(st_.w_top).pz - sim_->wall(st_.w_bot).pz;
  mem_->update_geometry();
  st_.v_s = mem_->volume(conv());
  st_.v_s_inner = mem_->volume(membrane::AreaConvention::inner);
  st_.bonds_broken_confine = st_.bonds_initial - bonds_->n_intact(core::BondKind::parallel);
  st_.dt_shear = sim_->params().dt;
  rot0_ = rotation_by_id(sim_->particles());
  {  // the sample's profile at the start of shear (D15): per tenth of the height
    const double zb = sim_->wall(st_.w_bot).pz, zt = sim_->wall(st_.w_top).pz;
    const double area = st_.h_s > 0 ? st_.v_s_inner / st_.h_s : area_ref();
    const auto prof = sample_profile(*sim_, bonds_.get(), 0, zb, zt, area, 10);
    profile0_ = profile_spread(prof);
    std::string csv = "slice,z_lo,z_hi,n_spheres,solid_fraction,coordination,bonds_per_sphere\n";
    for (std::size_t k = 0; k < prof.size(); ++k)
      csv += std::to_string(k) + "," + fmt(prof[k].z_lo) + "," + fmt(prof[k].z_hi) + "," +
             std::to_string(prof[k].n_spheres) + "," + fmt(prof[k].solid_fraction) + "," + fmt(prof[k].coordination) +
             "," + fmt(prof[k].bonds_per_sphere) + "\n";
    write_text_atomic(path("profile_start_of_shear.csv"), csv);
  }
  sim_->set_wall_velocity(st_.w_top, {0, 0, 0});
  sim_->set_wall_velocity(st_.w_bot, {0, 0, 0});  // bottom fixed in shear
  st_.servo_v = st_.servo_v_bot = 0;
  st_.next_snapshot = 0;
  if (!opt_.quiet) {
    if (progress_line_open_) std::fputc('\n', stderr), progress_line_open_ = false;
    std::fprintf(stderr, "[shear] start: H = %.3f mm, V = %.4g m^3, %llu bonds broken during confinement\n",
                 st_.h_s * 1e3, st_.v_s, static_cast<unsigned long long>(st_.bonds_broken_confine));
  }
}

void TriaxialRun::fail_numerical(const std::string& what) { throw NumericalError(what); }

void TriaxialRun::history_row() {
  const auto& ps = sim_->particles();
  const double zb = sim_->wall(st_.w_bot).pz, zt = sim_->wall(st_.w_top).pz, h = zt - zb;
  const double v = mem_->volume(conv()), v_in = mem_->volume(membrane::AreaConvention::inner);
  const double a = h > 0 ? v / h : area_ref();
  const double ft = sim_->wall_props(st_.w_top).force[2], fb = -sim_->wall_props(st_.w_bot).force[2];
  const double sigma1 = 0.5 * (ft + fb) / a;
  const double a0 = std::numbers::pi * 0.25 * sc_.sample.diameter * sc_.sample.diameter;
  const double ea = st_.stage == kShear ? axial_strain() : 0.0;
  const double ev = st_.stage == kShear && st_.v_s > 0 ? (st_.v_s - v) / st_.v_s : 0.0;
  // measurement spheres
  double s3m = 0, s1m = 0, por = 0, cn = 0, s3l = 0, srr = 0;
  const auto sph = spheres();
  for (const auto& s : sph) {
    const core::MeasureResult r = core::measure(*sim_, bonds_.get(), s, 0);
    s1m += r.principal[0], s3m += r.principal[2], por += r.porosity, cn += r.coordination;
    s3l += core::symmetric_eigenvalues(r.stress_love)[2];
    srr += 0.5 * (r.stress_pfc[0] + r.stress_pfc[4]);
  }
  if (!sph.empty()) {
    const double k = static_cast<double>(sph.size());
    s1m /= k, s3m /= k, por /= k, cn /= k, s3l /= k, srr /= k;
  }
  // contacts, unbalanced force, kinetic energy
  const auto& pl = sim_->pairs();
  double sum_fc = 0, f_radial = 0;
  std::size_t n_fc = 0;
  for (std::size_t c = 0; c < pl.size(); ++c)
    if (pl.overlap[c] >= 0) {
      sum_fc += std::sqrt(pl.f_x[c] * pl.f_x[c] + pl.f_y[c] * pl.f_y[c] + pl.f_z[c] * pl.f_z[c]);
      ++n_fc;
      const Index i = pl.i[c], j = pl.j[c];
      if ((ps.group[i] == 0) != (ps.group[j] == 0)) {  // membrane-sample: inward force on the sample ball
        const Index s = ps.group[i] == 0 ? i : j;
        const double sg = s == j ? 1.0 : -1.0, rr = std::sqrt(ps.x[s] * ps.x[s] + ps.y[s] * ps.y[s]);
        if (rr > 0) f_radial -= sg * (pl.f_x[c] * ps.x[s] + pl.f_y[c] * ps.y[s]) / rr;
      }
    }
  const double sigma3_contact = f_radial / (2 * std::numbers::pi * 0.5 * sc_.sample.diameter * h);
  // The sample's axial balance (D13): F_top - F_bottom (sample spheres on the platens) minus the
  // membrane's axial force on the sample = the sample's inertia and damping forces, which a
  // quasi-static test keeps small against the platen force.
  double f_mem_z = 0;
  for (std::size_t c = 0; c < pl.size(); ++c) {
    const Index i = pl.i[c], j = pl.j[c];
    if (pl.overlap[c] < 0 || (ps.group[i] == 0) == (ps.group[j] == 0)) continue;
    f_mem_z += ps.group[j] == 0 ? pl.f_z[c] : -pl.f_z[c];  // (f is the force on j)
  }
  double ft_s = 0, fb_s = 0;
  const auto& wl = sim_->wall_contacts();
  for (std::size_t c = 0; c < wl.size(); ++c) {
    if (ps.group[wl.p[c]] != 0) continue;
    if (wl.w[c] == st_.w_top) ft_s -= wl.f_z[c];
    else if (wl.w[c] == st_.w_bot) fb_s += wl.f_z[c];
  }
  const double imbalance = ft_s - fb_s - f_mem_z;

  // The sleeve's own axial force (D14), over the row gaps between the platens: mean and largest |.|.
  double n_mean = 0, n_max = 0;
  {
    const auto prof = mem_->ring_bonds().axial_force_profile(*sim_);
    const auto& rows = mem_->rows();
    std::size_t cnt = 0;
    for (std::size_t k = 0; k + 1 < rows.size(); ++k) {
      const double zk = 0.5 * (rows[k].geom.z_mean + rows[k + 1].geom.z_mean);
      if (zk <= zb || zk >= zt) continue;
      n_mean += prof[k], ++cnt;
      n_max = std::max(n_max, std::fabs(prof[k]));
    }
    if (cnt > 0) n_mean /= static_cast<double>(cnt);
  }
  double sum_fu = 0, ke = 0;
  std::size_t n_free = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.free_t[i] > 0) {
      const double v2 = ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i] + ps.vz[i] * ps.vz[i];
      ke += 0.5 * ps.mass[i] * v2;
      if (ps.group[i] == 0) {
        sum_fu += std::sqrt(ps.fx[i] * ps.fx[i] + ps.fy[i] * ps.fy[i] + ps.fz[i] * ps.fz[i]);
        ++n_free;
      }
    }
    if (ps.free_r[i] > 0 && ps.inv_inertia[i] > 0)
      ke += 0.5 * (ps.wx[i] * ps.wx[i] + ps.wy[i] * ps.wy[i] + ps.wz[i] * ps.wz[i]) / ps.inv_inertia[i];
  }
  const double unbalanced =
      n_fc > 0 && n_free > 0 ? (sum_fu / static_cast<double>(n_free)) / (sum_fc / static_cast<double>(n_fc)) : 0.0;
  // bonds broken since the last row, by mode
  const auto& log = bonds_->breakage_log();
  for (; st_.log_seen < log.size(); ++st_.log_seen) {
    const auto& b = log[st_.log_seen];
    if (bonds_->kind[b.bond] != core::BondKind::parallel) continue;
    if (b.mode == core::BreakMode::tension) ++st_.broken_tension;
    else ++st_.broken_shear;
  }
  const std::uint64_t intact = bonds_->n_intact(core::BondKind::parallel);
  const std::uint64_t broken = st_.bonds_initial - intact;
  const double q = sigma1 - st_.p_applied;
  const int written = std::fprintf(
      hist_,
      "%llu,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%zu,%llu,%llu,%s,%s,%s,%s,%s,%s,%s,%s,%llu,%llu,%llu,%s,%s,%s,%s,%s,%s,%s,%s,%s\n",
      static_cast<unsigned long long>(sim_->step_count()), fmt(sim_->time()).c_str(), stage_name(st_.stage),
      fmt(ea).c_str(), fmt(ev).c_str(), fmt(q).c_str(), fmt(sigma1).c_str(), fmt(st_.p_applied).c_str(),
      fmt(s3m).c_str(), fmt(v).c_str(), fmt(ft).c_str(), fmt(fb).c_str(), sim_->count_contacts(),
      static_cast<unsigned long long>(intact), static_cast<unsigned long long>(broken), fmt(cn).c_str(),
      fmt(por).c_str(), fmt(ke).c_str(), fmt(unbalanced).c_str(), fmt(sim_->params().dt).c_str(),
      fmt(0.5 * (ft + fb) / a0).c_str(), fmt(s1m - s3m).c_str(), fmt(v_in).c_str(),
      static_cast<unsigned long long>(st_.broken_tension), static_cast<unsigned long long>(st_.broken_shear),
      static_cast<unsigned long long>(mem_->n_growth_events()), fmt(s1m).c_str(), fmt(s3l).c_str(), fmt(srr).c_str(),
      fmt(sigma3_contact).c_str(), fmt(imbalance).c_str(), fmt(f_mem_z).c_str(), fmt(n_mean).c_str(),
      fmt(n_max).c_str(), fmt(sim_->params().damping_dvz_dz).c_str());
  if (written < 0) throw IoError(path("history.csv") + ": write failed: " + std::strerror(errno));
  if (st_.stage == kShear) rows_.push_back({ea, ev, q, s3m, sigma3_contact});
}

double TriaxialRun::unbalanced_ratio() const {
  // mean unbalanced force of the free sample spheres / mean contact force (docs/model.md §2.3)
  const auto& ps = sim_->particles();
  const auto& pl = sim_->pairs();
  double sum_fc = 0, sum_fu = 0;
  std::size_t n_fc = 0, n_free = 0;
  for (std::size_t c = 0; c < pl.size(); ++c)
    if (pl.overlap[c] >= 0) {
      sum_fc += std::sqrt(pl.f_x[c] * pl.f_x[c] + pl.f_y[c] * pl.f_y[c] + pl.f_z[c] * pl.f_z[c]);
      ++n_fc;
    }
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.free_t[i] > 0 && ps.group[i] == 0) {
      sum_fu += std::sqrt(ps.fx[i] * ps.fx[i] + ps.fy[i] * ps.fy[i] + ps.fz[i] * ps.fz[i]);
      ++n_free;
    }
  return n_fc > 0 && n_free > 0 ? (sum_fu / static_cast<double>(n_free)) / (sum_fc / static_cast<double>(n_fc)) : 0.0;
}

void TriaxialRun::check_and_control() {
  const double zb = sim_->wall(st_.w_bot).pz, zt = sim_->wall(st_.w_top).pz, h = zt - zb;
  const double a = h > 0 ? mem_->volume(conv()) / h : area_ref();
  const double ft = sim_->wall_props(st_.w_top).force[2];
  const double unbalanced = unbalanced_ratio();
  // health: engine checks, then the membrane monitors
  // (the membrane monitors first: a membrane failure also shows up as an engine overlap, and the
  // membrane diagnosis names the mechanism)
  for (const auto& e : mem_->check_health()) {
    if (e.kind == membrane::MonitorEvent::penetration || e.kind == membrane::MonitorEvent::gap)
      fail_numerical("membrane monitor: " + e.describe());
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

  // stage transition of the hold: equilibrium (docs/model.md §2.3)
  if (st_.stage == kHold) {
    const double sig_zz = ft / a;
    const bool eq = unbalanced < sc_.loading.equilibrium_ratio &&
                    std::fabs(sig_zz - sc_.loading.confining_pressure) < 0.01 * sc_.loading.confining_pressure;
    if (eq || st_.stage_steps >= sc_.loading.max_hold_steps) {
      st_.steps_hold = st_.stage_steps;
      begin_shear();
      snapshot(0.0);
      write_checkpoint();
    }
  }
}

void TriaxialRun::snapshot(double time_value) {
  if (sc_.output.snapshot_every_strain <= 0) return;
  char name[64];
  std::snprintf(name, sizeof name, "snap_%05llu.vtp", static_cast<unsigned long long>(st_.n_snapshots));
  SnapshotFields f;
  f.bonds_intact = bonds_per_particle(sim_->particles(), *bonds_);
  if (!rot0_.empty()) f.rotation_shear = rotation_since(sim_->particles(), rot0_);
  write_vtp(path(std::string("snapshots/") + name), sim_->particles(), f);
  pvd_times_.push_back(time_value);
  pvd_->add(time_value, name);
  ++st_.n_snapshots;
}

void TriaxialRun::after_step() {
  ++st_.stage_steps;
  const bool row = sim_->step_count() % sc_.output.history_every == 0;
  if (st_.stage == kConfine && st_.stage_steps >= sc_.loading.confine_ramp_steps) {
    st_.steps_confine = st_.stage_steps;
    st_.stage = kHold;
    st_.stage_steps = 0;
    if (sc_.loading.max_hold_steps == 0) {
      begin_shear();
      snapshot(0.0);
    }
    write_checkpoint();
  }
  if (row) history_row();
  if (sim_->step_count() % sc_.numerics.check_every == 0) check_and_control();
  if (st_.stage == kShear) {
    const double ea = axial_strain();
    if (sc_.output.snapshot_every_strain > 0 && ea >= st_.next_snapshot + sc_.output.snapshot_every_strain) {
      st_.next_snapshot += sc_.output.snapshot_every_strain;
      snapshot(ea);
    }
    if (ea >= sc_.loading.target_axial_strain) {
      if (!row) history_row();
      st_.stage = kDone;
      try {  // the shear's results are in memory: summary.json is written even if these fail (finish)
        if (sc_.output.snapshot_every_strain > 0 && (pvd_times_.empty() || pvd_times_.back() != ea)) snapshot(ea);
        write_checkpoint();
      } catch (const std::exception& e) {
        final_io_error_ = e.what();
      }
    }
  }
  if (row && sc_.output.checkpoint_every_seconds > 0 && st_.stage != kDone) {
    const auto now = std::chrono::steady_clock::now();
    if (std::chrono::duration<double>(now - t_ckpt_).count() >= sc_.output.checkpoint_every_seconds) write_checkpoint();
  }
}

void TriaxialRun::progress(bool force) {
  if (opt_.quiet) return;
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - t_progress_).count();
  double frac = 0;
  std::string what;
  char buf[200];
  if (st_.stage == kConfine) {
    frac = static_cast<double>(st_.stage_steps) / static_cast<double>(sc_.loading.confine_ramp_steps);
    std::snprintf(buf, sizeof buf, "p = %.3f MPa", st_.p_applied * 1e-6);
  } else if (st_.stage == kHold) {
    frac = sc_.loading.max_hold_steps
               ? static_cast<double>(st_.stage_steps) / static_cast<double>(sc_.loading.max_hold_steps)
               : 1;
    std::snprintf(buf, sizeof buf, "hold %llu steps", static_cast<unsigned long long>(st_.stage_steps));
  } else if (st_.stage == kShear) {
    frac = axial_strain() / sc_.loading.target_axial_strain;
    std::snprintf(buf, sizeof buf, "axial strain %.2f %%", 100 * axial_strain());
  } else if (st_.stage == kGenerate) {
    const auto& g = st_.gen;
    const double total = 50.0 * 400 + static_cast<double>(sc_.sample.max_consolidation_steps) + 200;
    frac = (g.growth_done * 400.0 + g.growth_steps + static_cast<double>(g.consolidation_steps) +
            static_cast<double>(g.relaxation_steps)) /
           total;
    if (g.phase == core::CylinderSampleState::growth)
      std::snprintf(buf, sizeof buf, "radius growth %d/50", g.growth_done);
    else if (g.phase == core::CylinderSampleState::consolidation)
      std::snprintf(buf, sizeof buf, "consolidation, platens at %.1f / %.1f kPa (target %.1f)", g.sig_top * 1e-3,
                    g.sig_bot * 1e-3, sc_.sample.consolidation_stress * 1e-3);
    else std::snprintf(buf, sizeof buf, "relaxation");
  } else {
    return;
  }
  what = buf;
  if (tty_) {
    if (!force && since < 0.5) return;
    const double rate = static_cast<double>(sim_->step_count() - progress_steps_) / std::max(since, 1e-9);
    progress_steps_ = sim_->step_count();
    t_progress_ = now;
    std::string eta;
    if (st_.stage == kShear && frac > 0) {
      const double el = std::chrono::duration<double>(now - t_start_).count();
      (void)el;
      const double rem_strain = sc_.loading.target_axial_strain - axial_strain();
      const double dt_strain = sc_.loading.platen_velocity * sim_->params().dt / std::max(st_.h_s, 1e-12);
      const double rem_s = rem_strain / std::max(dt_strain, 1e-30) / std::max(rate, 1e-9);
      char e[64];
      std::snprintf(e, sizeof e, " | ETA %dm%02ds", static_cast<int>(rem_s / 60),
                    static_cast<int>(std::fmod(rem_s, 60)));
      eta = e;
    }
    std::fprintf(stderr, "\r[%s] %s | step %llu | %.0f steps/s%s   ", stage_name(st_.stage), what.c_str(),
                 static_cast<unsigned long long>(sim_->step_count()), rate, eta.c_str());
    std::fflush(stderr);
    progress_line_open_ = true;
  } else {
    if (!force && frac < last_logged_fraction_ + 0.05) return;
    last_logged_fraction_ = std::floor(frac * 20) / 20;
    const double el = std::chrono::duration<double>(now - t_loop_).count();
    const double rate = static_cast<double>(sim_->step_count() - loop_steps_) / std::max(el, 1e-9);
    std::fprintf(stderr, "[%s] %s | step %llu | %.0f steps/s\n", stage_name(st_.stage), what.c_str(),
                 static_cast<unsigned long long>(sim_->step_count()), rate);
  }
}

int TriaxialRun::interrupted(int sig) {
  write_checkpoint();
  write_summary("interrupted", std::string("signal ") + std::to_string(sig));
  if (progress_line_open_) std::fputc('\n', stderr), progress_line_open_ = false;
  std::fprintf(stderr,
               "triax run: interrupted by signal %d at step %llu (stage %s); checkpoint written; continue "
               "with triax run --resume %s\n",
               sig, static_cast<unsigned long long>(sim_->step_count()), stage_name(st_.stage), opt_.out_dir.c_str());
  return kExitInterrupted;
}

int TriaxialRun::main_loop() {
  tty_ = isatty(fileno(stderr)) != 0;
  progress_steps_ = loop_steps_ = sim_->step_count();
  t_loop_ = t_progress_ = std::chrono::steady_clock::now();
  std::int32_t last_stage = st_.stage;
  try {
    if (st_.stage == kGenerate) {
      if (!tty_) progress(true);
      if (!run_generation()) return interrupted(g_signal.load());
      end_generation();
      last_stage = st_.stage;
      last_logged_fraction_ = -1;
      loop_steps_ = sim_->step_count();
      t_loop_ = std::chrono::steady_clock::now();
    }
    while (st_.stage != kDone) {
      if (const int sig = g_signal.load()) return interrupted(sig);
      const bool timed = st_.stage == kShear && mem_;
      const auto t0 = timed ? std::chrono::steady_clock::now() : std::chrono::steady_clock::time_point{};
      const double m0 = timed ? mem_->own_seconds() : 0.0;
      control();
      sim_->step();
      after_step();
      if (timed) {
        shear_step_wall_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        shear_membrane_wall_ += mem_->own_seconds() - m0;
        ++shear_steps_timed_;
      }
      if (st_.stage != last_stage) {
        last_logged_fraction_ = -1;
        last_stage = st_.stage;
        if (!tty_) progress(true);
      }
      progress(false);
    }
  } catch (const NumericalError& e) {
    if (progress_line_open_) std::fputc('\n', stderr);
    if (hist_) std::fflush(hist_);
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
    if (progress_line_open_) std::fputc('\n', stderr), progress_line_open_ = false;
    try {
      write_summary("failed", e.what());
    } catch (const std::exception& w) {
      std::fprintf(stderr, "triax run: %s\n", w.what());
    }
    throw;
  }
  if (progress_line_open_) std::fputc('\n', stderr), progress_line_open_ = false;
  return finish();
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
  const std::string header = kHistoryHeader;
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

void TriaxialRun::open_history(bool truncate_to_checkpoint) {
  const std::string p = path("history.csv");
  if (truncate_to_checkpoint) {
    std::error_code ec;
    check_history();
    fs::resize_file(p, st_.history_bytes, ec);
    if (ec) throw IoError(p + ": cannot truncate: " + ec.message());
    hist_ = std::fopen(p.c_str(), "ab");
  } else {
    hist_ = std::fopen(p.c_str(), "wb");
    if (hist_ && std::fputs(kHistoryHeader, hist_) < 0) throw IoError(p + ": write failed: " + std::strerror(errno));
  }
  if (!hist_) throw IoError(p + ": cannot open for writing: " + std::strerror(errno));
}

// RunState and ShearRow by their fields (run_state.hpp).
template <class V> void fields(V& v, RunState& s) { run_state_fields(v, s); }
template <class V> void fields(V& v, ShearRow& r) { shear_row_fields(v, r); }

void TriaxialRun::write_checkpoint() {
  if (std::fflush(hist_) != 0 || std::ferror(hist_))
    throw IoError(path("history.csv") + ": write failed: " + std::strerror(errno));
  st_.history_bytes = static_cast<std::uint64_t>(std::ftell(hist_));
  const auto now = std::chrono::steady_clock::now();
  OutArchive ar;
  const std::string cfg = to_toml(sc_);
  RunState s = st_;
  s.wall_seconds += std::chrono::duration<double>(now - t_start_).count();
  s.steps_timed += sim_->step_count() - steps_start_;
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
  t_ckpt_ = std::chrono::steady_clock::now();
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
      (r.stage == kHold && r.stage_steps > sc_.loading.max_hold_steps + sc_.output.history_every))
    bad("steps of stage " + std::string(stage_name(r.stage)));
  if (r.stage >= kShear && (!positive(r.h_s) || !positive(r.v_s) || !positive(r.v_s_inner) || !positive(r.dt_shear) ||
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

void TriaxialRun::write_summary(const std::string& status, const std::string& message) {
  write_text_atomic(path("summary.json"), summary_text(status, message));
}

std::string TriaxialRun::summary_text(const std::string& status, const std::string& message) {
  JsonObject j;
  j.add("name", sc_.name);
  j.add("status", status);
  if (!message.empty()) j.add("message", message);
  // shear-curve results
  double q_peak = 0, ea_peak = 0, ea_dil = 0, s3dev = 0;
  for (const auto& r : rows_) {
    if (r.q > q_peak) q_peak = r.q, ea_peak = r.ea;
    const double p = sc_.loading.confining_pressure;
    s3dev = std::max(s3dev, std::fabs(r.s3m - p) / p);
  }
  // maximum rate of dilation -d(eps_v)/d(eps_a): eps_v resampled on a 0.05 % strain grid, slope over +-0.25 %
  if (rows_.size() >= 2) {
    const double de = 0.0005, half = 0.0025;
    const double e_end = rows_.back().ea;
    std::vector<double> grid_ev;
    std::size_t k = 0;
    for (double e = 0; e <= e_end; e += de) {
      while (k + 1 < rows_.size() && rows_[k + 1].ea < e) ++k;
      const auto& a = rows_[k];
      const auto& b = rows_[std::min(k + 1, rows_.size() - 1)];
      const double t = b.ea > a.ea ? std::clamp((e - a.ea) / (b.ea - a.ea), 0.0, 1.0) : 0.0;
      grid_ev.push_back(a.ev + t * (b.ev - a.ev));
    }
    const auto w = static_cast<std::size_t>(std::lround(half / de));
    double best = -1e300;
    for (std::size_t i = w; i + w < grid_ev.size(); ++i) {
      const double rate = -(grid_ev[i + w] - grid_ev[i - w]) / (2 * half);
      if (rate > best) best = rate, ea_dil = static_cast<double>(i) * de;
    }
  }
  j.add("peak_deviatoric_stress", q_peak);
  j.add("axial_strain_at_peak", ea_peak);
  j.add("axial_strain_at_max_dilation_rate", ea_dil);
  j.add("max_sigma3_deviation", s3dev);
  j.add("final_axial_strain", rows_.empty() ? 0.0 : rows_.back().ea);
  j.add("final_volumetric_strain", rows_.empty() ? 0.0 : rows_.back().ev);
  j.add("final_deviatoric_stress", rows_.empty() ? 0.0 : rows_.back().q);
  j.add("confining_pressure", sc_.loading.confining_pressure);
  j.add("steps", static_cast<std::uint64_t>(sim_->step_count()));
  j.add("steps_generation", st_.gen_steps);
  j.add("steps_confinement", st_.steps_confine + st_.steps_hold);
  j.add("dt_shear", st_.dt_shear);
  j.add("n_sample", st_.n_sample);
  j.add("n_membrane", st_.n_membrane);
  j.add("bonds_initial", st_.bonds_initial);
  const std::uint64_t broken = st_.bonds_initial - bonds_->n_intact(core::BondKind::parallel);
  j.add("bonds_broken", broken);
  j.add("bonds_broken_confinement", st_.stage >= kShear ? st_.bonds_broken_confine : broken);
  j.add("bonds_broken_shear", st_.stage >= kShear ? broken - st_.bonds_broken_confine : std::uint64_t(0));
  j.add("hoop_growth_events", static_cast<std::uint64_t>(mem_ ? mem_->n_growth_events() : 0));
  j.add("monitor_warnings", st_.monitor_warnings);
  j.add("density_scaling", sc_.numerics.density_scaling);
  // sigma3 within the paper's 5 % band during shear (measurement spheres and membrane contact traction)
  double s3c_dev = 0;
  for (const auto& r : rows_)
    s3c_dev = std::max(s3c_dev, std::fabs(r.s3c - sc_.loading.confining_pressure) / sc_.loading.confining_pressure);
  j.add("max_sigma3_contact_deviation", s3c_dev);
  j.add("sigma3_within_5pct", s3dev <= 0.05 && s3c_dev <= 0.05);
  // the sample's profile at the start of shear (D15): ends against the interior
  j.add("profile_interior_solid_fraction", profile0_.interior_solid_fraction);
  j.add("profile_max_solid_fraction_dev", profile0_.max_solid_fraction_dev);
  j.add("profile_interior_bonds_per_sphere", profile0_.interior_bonds_per_sphere);
  j.add("profile_max_bonds_per_sphere_rel_dev", profile0_.max_bonds_rel_dev);
  j.add("profile_max_coordination_rel_dev", profile0_.max_coordination_rel_dev);
  // the failure mode: shear band in the rotation since the start of shear, and the bulge
  if (mem_ && st_.stage >= kShear && !rot0_.empty()) {
    const double zb = sim_->wall(st_.w_bot).pz, zt = sim_->wall(st_.w_top).pz;
    // slab 5 mean diameters thick; the layers within 1.5 d_max of the platens and the membrane left out
    const BandResult b = detect_band(*sim_, 0, rotation_since(sim_->particles(), rot0_), zb, zt,
                                     5 * 0.5 * (sc_.sample.d_min + sc_.sample.d_max), 1.5 * sc_.sample.d_max,
                                     0.5 * sc_.sample.diameter - 1.5 * sc_.sample.d_max);
    j.add("band_found", b.found);
    j.add("band_dip_deg", b.dip_deg);
    j.add("band_dip_direction_deg", b.dip_direction_deg);
    j.add("band_axis_height", b.z_axis);
    j.add("band_contrast", b.contrast);
    j.add("band_rotation_share", b.share);
    j.add("band_sphere_fraction", b.fraction_inside);
    j.add("band_thickness", b.thickness);
    const BulgeProfile bp = bulge_profile(*mem_, *sim_, zb, zt);
    j.add("bulge_index", bp.index);
    std::string t;
    for (std::size_t k = 0; k < bp.tenths.size(); ++k) t += (k ? "," : "") + fmt(bp.tenths[k]);
    j.add("bulge_profile_tenths", t);
  }
  j.add("version", std::string(DEM_VERSION) + " (git " + DEM_GIT_HASH + ")");
  // timing (differs between runs; everything above is a pure function of the input)
  const double wall =
      st_.wall_seconds + std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start_).count();
  // particle-steps of this run's processes: generation steps with the sample only, then everything
  const double steps = static_cast<double>(st_.steps_timed + sim_->step_count() - steps_start_);
  // generation steps count only if this run made the sample (a loaded sample's are not in `steps`)
  const bool made_sample = steps + static_cast<double>(st_.gen_steps) > static_cast<double>(sim_->step_count());
  const double gen = made_sample ? std::min(steps, static_cast<double>(st_.gen_steps)) : 0.0;
  const double pst =
      gen * static_cast<double>(st_.n_sample) + (steps - gen) * static_cast<double>(sim_->particles().size());
  j.add("threads", static_cast<std::int64_t>(opt_.threads));
  // The build's instruction set: results do not depend on it (docs/determinism.md), speed does.
  j.add("simd", std::string(DEM_SIMD_CHOICE) + ": " + dem::kernels::simd_arch_name() + " x" +
                    std::to_string(dem::kernels::kBatch));
  j.add("wall_seconds", wall);
  j.add("particle_steps_per_second", wall > 0 ? pst / wall : 0.0);
  // The membrane's own work (update + ring bonds) against full steps of the shear stage, this
  // process only (a resumed run times the part after the resume).
  j.add("timing_shear_steps", shear_steps_timed_);
  j.add("timing_shear_step_seconds", shear_step_wall_);
  j.add("timing_shear_membrane_seconds", shear_membrane_wall_);
  j.add("timing_shear_membrane_share", shear_step_wall_ > 0 ? shear_membrane_wall_ / shear_step_wall_ : 0.0);
  return j.str();
}

int TriaxialRun::finish() {
  std::string problem = final_io_error_;
  if (std::fflush(hist_) != 0 || std::ferror(hist_))
    problem += (problem.empty() ? "" : "; ") + path("history.csv") + ": write failed: " + std::strerror(errno);
  const std::string message = problem.empty() ? "" : "the shear finished, but: " + problem;
  std::string text;
  try {
    text = summary_text("completed", message);
    write_text_atomic(path("summary.json"), text);
  } catch (const std::exception& e) {
    if (progress_line_open_) std::fputc('\n', stderr), progress_line_open_ = false;
    std::fprintf(stderr, "triax run: the shear finished, but %s could not be written: %s%s%s\nIts contents:\n%s",
                 path("summary.json").c_str(), e.what(), problem.empty() ? "" : "; also: ", problem.c_str(),
                 text.c_str());
    return kExitBadInput;
  }
  {  // say so when sigma3 left the paper's 5 % band (also summary.json: sigma3_within_5pct)
    const double p = sc_.loading.confining_pressure;
    double d_m = 0, d_c = 0;
    for (const auto& r : rows_)
      d_m = std::max(d_m, std::fabs(r.s3m - p) / p), d_c = std::max(d_c, std::fabs(r.s3c - p) / p);
    if (d_m > 0.05 || d_c > 0.05)
      std::fprintf(stderr,
                   "[warning] sigma3 left the 5 %% band of p during shear: max |sigma3 - p| / p = %.1f %% (measurement "
                   "spheres), %.1f %% (membrane contact traction); summary.json: sigma3_within_5pct = false\n",
                   100 * d_m, 100 * d_c);
  }
  std::string msg;
  const bool plotted = problem.empty() && opt_.plots && run_plots(opt_.out_dir, msg);
  if (!opt_.quiet) {
    const double wall =
        st_.wall_seconds + std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start_).count();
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
    pvd_ = std::make_unique<PvdIndex>(path("snapshots/triax.pvd"));
    open_history(false);
    t_start_ = std::chrono::steady_clock::now();
    if (loaded) {
      install_bonds_and_membrane();
      st_.stage = kConfine;
      st_.stage_steps = 0;
    } else {
      begin_generation();
    }
    write_checkpoint();
  } catch (...) {
    if (hist_) std::fclose(hist_), hist_ = nullptr;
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
  pvd_ = std::make_unique<PvdIndex>(path("snapshots/triax.pvd"));
  for (std::size_t k = 0; k < pvd_times_.size(); ++k) {
    char name[64];
    std::snprintf(name, sizeof name, "snap_%05zu.vtp", k);
    pvd_->add(pvd_times_[k], name);
  }
  open_history(true);
  t_start_ = t_ckpt_ = std::chrono::steady_clock::now();
  steps_start_ = sim_->step_count();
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
