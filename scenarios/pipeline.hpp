// The triaxial pipeline's parts (issue 17 item 3; ARCHITECTURE.md "Stages and observers").
//
// A run is a sequence of stages driven by one loop (triaxial.cpp): generate, assemble (bonds and
// membrane), confine, hold, shear. A stage owns the physics of its part of the test: what it sets up
// when it begins, the loads and servo before every step, and when it ends. Observers read the state
// after every step and at stage changes and write the outputs (history.csv, snapshots, periodic
// checkpoints, progress, summary.json); an observer never changes the trajectory, so no output
// interval changes the physics. The health checks and the timestep control run in the loop on their
// own interval (numerics.check_every).
//
// A new loading path (extension, cyclic loading, constant p, constant volume) is one new Stage in the
// pipeline (make_stages); a new output is one new Observer (make_observers).
#pragma once
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "dem/core/bond_store.hpp"
#include "dem/core/scenes.hpp"
#include "dem/core/simulation.hpp"
#include "dem/membrane/membrane.hpp"
#include "analysis.hpp"
#include "config.hpp"
#include "output.hpp"
#include "run_state.hpp"
#include "triaxial.hpp"

namespace dem::scenarios {

/// Bad input discovered while running (a saved sample, a checkpoint, a sample that packed to another
/// height than asked): exit 2.
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Wall-clock bookkeeping of this process (timing only, never state).
struct RunClock {
  using time_point = std::chrono::steady_clock::time_point;
  time_point t_start = std::chrono::steady_clock::now(), t_ckpt = t_start;
  std::uint64_t steps_start = 0;  // the step count when this process began stepping
  // The membrane's share of a full step during shear (Membrane::own_seconds against loop iterations).
  double shear_step_wall = 0, shear_membrane_wall = 0;
  std::uint64_t shear_steps_timed = 0;
};

/// What stages and observers see of a run: the scenario, the engine objects and the run's state.
struct RunContext {
  const Scenario& sc;
  const RunOptions& opt;
  core::Simulation& sim;
  core::BondStore& bonds;
  std::unique_ptr<membrane::Membrane>& mem;  // created by the assemble stage
  RunState& st;
  std::vector<ShearRow>& rows;     // shear rows (history observer), for the summary
  std::vector<double>& rot0;       // accumulated rotation by id at the start of shear
  ProfileSpread& profile0;         // the sample's profile at the start of shear
  std::vector<double>& pvd_times;  // snapshot times (snapshot observer)
  RunClock& clock;
  /// Writes the checkpoint, and saves the generated sample (the loop owns the file layouts).
  std::function<void()> write_checkpoint, save_sample;
  /// A progress line of the terminal is open: a message first ends it.
  bool progress_line_open = false;

  std::string path(const std::string& rel) const;
  membrane::AreaConvention conv() const;
  /// The membrane's mean cross-section (the sample's nominal one before the membrane exists).
  double area_ref() const;
  /// Axial strain since the start of shear (0 before).
  double axial_strain() const;
  /// Ends an open progress line (before a message on stderr).
  void end_progress_line();
};

class Stage {
 public:
  virtual ~Stage() = default;
  virtual StageId id() const = 0;
  /// Entering the stage (not called again when a run resumes inside it).
  virtual void begin(RunContext&) {}
  /// Leaving it (before the observers hear of the change).
  virtual void end(RunContext&) {}
  /// True for a stage that takes no steps (assemble; a hold of max_hold_steps = 0): the loop goes on to
  /// the next stage right after begin.
  virtual bool instant(const RunContext&) const { return false; }
  /// Before every step: loads, servo, the damping frame.
  virtual void control(RunContext&) {}
  /// After every step and its outputs (check_step: the health checks ran at this step); true ends the
  /// stage at this step.
  virtual bool ended(RunContext&, bool /*check_step*/) { return false; }
  /// Progress within the stage in [0, 1] and a short status text.
  virtual double progress(const RunContext&, std::string& text) const = 0;
  /// A stage that steps the engine itself (generation); the loop calls this instead of step/control.
  /// `tick` runs after every step and returns false to stop (a signal): then this returns false and the
  /// state is resumable.
  virtual bool drive(RunContext&, const std::function<bool()>& /*tick*/) { return true; }
  virtual bool drives_itself() const { return false; }
};

class Observer {
 public:
  virtual ~Observer() = default;
  /// After every step (the stage's ended() test follows).
  virtual void after_step(RunContext&, const Stage&) {}
  /// The stage `from` has ended; `next` is the stage that follows (kDone at the end of the test).
  virtual void stage_ending(RunContext&, const Stage& /*from*/, StageId /*next*/) {}
  /// A stage that takes steps has begun (or kDone: the test is complete; `stage` is then the last one).
  virtual void stage_begun(RunContext&, const Stage&, StageId /*now*/) {}
};

/// The triaxial test's stages, in order: generate, assemble, confine, hold, shear.
std::vector<std::unique_ptr<Stage>> make_stages();

/// The history observer owns history.csv (the column table is written once in observers.cpp).
class HistoryObserver : public Observer {
 public:
  explicit HistoryObserver(std::string path) : path_(std::move(path)) {}
  ~HistoryObserver() override;
  /// Opens history.csv: a new file with its header, or (resume) the existing one cut back to `bytes`.
  void open(bool truncate_to, std::uint64_t bytes);
  /// Flushes and returns the file's size (the checkpoint records it). Throws IoError.
  std::uint64_t flush();
  void close();
  void after_step(RunContext& c, const Stage&) override;
  void stage_ending(RunContext& c, const Stage& from, StageId next) override;
  /// Writes the row of the current step (throws IoError).
  void row(RunContext& c);

 private:
  std::string path_;
  std::FILE* f_ = nullptr;
  std::uint64_t last_row_step_ = ~std::uint64_t{0};
};

/// Snapshots (VTP + PVD index): at the start of shear, every output.snapshot_every_strain, and at the end.
class SnapshotObserver : public Observer {
 public:
  explicit SnapshotObserver(std::unique_ptr<PvdIndex> pvd) : pvd_(std::move(pvd)) {}
  void after_step(RunContext& c, const Stage&) override;
  void stage_begun(RunContext& c, const Stage&, StageId now) override;
  void write(RunContext& c, double time_value);

 private:
  std::unique_ptr<PvdIndex> pvd_;
};

/// Checkpoints: at every stage change and every output.checkpoint_every_seconds.
class CheckpointObserver : public Observer {
 public:
  void after_step(RunContext& c, const Stage&) override;
  void stage_begun(RunContext& c, const Stage&, StageId now) override;
};

/// The progress line (a terminal) or progress log lines (a pipe, every 5 %).
class ProgressObserver : public Observer {
 public:
  explicit ProgressObserver(bool tty) : tty_(tty) {}
  void after_step(RunContext& c, const Stage& s) override { show(c, s, false); }
  void stage_begun(RunContext& c, const Stage& s, StageId now) override;
  void show(RunContext& c, const Stage& s, bool force);
  /// A new stretch of stepping begins (after a resume or the generation): rates count from here.
  void restart(const RunContext& c);

 private:
  bool tty_;
  RunClock::time_point t_progress_ = std::chrono::steady_clock::now(), t_loop_ = t_progress_;
  std::uint64_t progress_steps_ = 0, loop_steps_ = 0;
  double last_logged_fraction_ = -1;
};

/// summary.json: the shear curve's results, the sample's profile, the failure mode, the run's timing.
std::string summary_text(const RunContext& c, const std::string& status, const std::string& message);

/// history.csv's header line (from the column table).
std::string history_header();

/// Formats for outputs and messages.
std::string fmt(double v);   // %.10g
std::string num4(double v);  // 4 significant digits

}  // namespace dem::scenarios
