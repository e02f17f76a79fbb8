// The run's checkpointed state (RunState, ShearRow; the stage ids) and the sections of a checkpoint and
// a saved sample beyond the engine objects (triaxial.cpp; archive format: core/archive.hpp), each
// described once, for writing and for reading. A new member of RunState (or ShearRow) needs its line
// in run_state_fields (shear_row_fields) below, next to its declaration: a
// checkpoint written before it existed loads with the member at its default; bump kRunSectionVersion
// when the meaning of a stored member changes.
#pragma once
#include <limits>
#include <vector>
#include <cmath>
#include <algorithm>
#include <cstdint>
#include "analysis.hpp"
#include "dem/core/archive.hpp"
#include "dem/core/scenes.hpp"

namespace dem::scenarios {

/// The stages' identities, as stored in checkpoints (values fixed; kAssemble takes no steps and is
/// never a checkpoint's stage).
enum StageId : std::int32_t { kGenerate = 0, kConfine = 1, kHold = 2, kShear = 3, kDone = 4, kAssemble = 5 };
const char* stage_name(std::int32_t s);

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
/// One history row of the shear stage, kept for summary.json.
struct ShearRow {
  double ea, ev, q, s3m, s3c;  // s3c: sigma3 from the membrane's contact traction
  // The whole sample's (sigma_xx + sigma_yy) / 2 (sigma_h_sample); NaN in rows of a checkpoint written
  // before it existed (left out of the summary's maximum).
  double sh = std::numeric_limits<double>::quiet_NaN();
};

inline constexpr std::uint32_t kRunSectionVersion = 1;     ///< the checkpoint's "run" section
inline constexpr std::uint32_t kSampleSectionVersion = 1;  ///< the saved sample's "sample" section

/// RunState, member by member.
template <class V, class S> void run_state_fields(V& v, S& s) {
  v("stage", s.stage), v("stage_steps", s.stage_steps), v("w_bot", s.w_bot), v("w_top", s.w_top);
  v("w_cyl", s.w_cyl), v("h0", s.h0), v("h_s", s.h_s), v("v_s", s.v_s), v("v_s_inner", s.v_s_inner);
  v("p_applied", s.p_applied), v("bonds_initial", s.bonds_initial), v("bonds_broken_confine", s.bonds_broken_confine);
  v("log_seen", s.log_seen), v("broken_tension", s.broken_tension), v("broken_shear", s.broken_shear);
  v("next_snapshot", s.next_snapshot), v("n_snapshots", s.n_snapshots), v("history_bytes", s.history_bytes);
  v("n_sample", s.n_sample), v("n_membrane", s.n_membrane), v("gen_steps", s.gen_steps);
  v("steps_confine", s.steps_confine), v("steps_hold", s.steps_hold), v("monitor_warnings", s.monitor_warnings);
  v("dt_shear", s.dt_shear), v("servo_v", s.servo_v), v("servo_v_bot", s.servo_v_bot);
  v("wall_seconds", s.wall_seconds), v("steps_timed", s.steps_timed), v("gen", s.gen);
}

/// The largest |x - p| / p over the shear rows of the measurement spheres' sigma3, the membrane's contact
/// traction and the whole sample's (sigma_xx + sigma_yy) / 2 (rows without it, NaN, left out): the
/// summary's max_sigma3_deviation, max_sigma3_contact_deviation, max_sigma_h_sample_deviation and the
/// end-of-run warning.
struct Sigma3Deviations {
  double spheres = 0, contact = 0, sample = 0;
  bool within_5pct() const { return spheres <= 0.05 && contact <= 0.05; }  // the paper's check (not `sample`)
};
inline Sigma3Deviations sigma3_deviations(const std::vector<ShearRow>& rows, double p) {
  Sigma3Deviations d;
  for (const ShearRow& r : rows) {
    d.spheres = std::max(d.spheres, std::fabs(r.s3m - p) / p),
    d.contact = std::max(d.contact, std::fabs(r.s3c - p) / p);
    if (std::isfinite(r.sh)) d.sample = std::max(d.sample, std::fabs(r.sh - p) / p);
  }
  return d;
}

/// ShearRow: one row of the shear (the summary's peak and residual values).
template <class V, class R> void shear_row_fields(V& v, R& r) {
  v("ea", r.ea), v("ev", r.ev), v("q", r.q), v("s3m", r.s3m), v("s3c", r.s3c), v("sh", r.sh);
}

template <class V> void fields(V& v, RunState& s) { run_state_fields(v, s); }
template <class V> void fields(V& v, ShearRow& r) { shear_row_fields(v, r); }

template <class V> void fields(V& v, ProfileSpread& p) {
  v("max_solid_fraction_dev", p.max_solid_fraction_dev), v("max_bonds_rel_dev", p.max_bonds_rel_dev);
  v("max_coordination_rel_dev", p.max_coordination_rel_dev), v("interior_solid_fraction", p.interior_solid_fraction);
  v("interior_bonds_per_sphere", p.interior_bonds_per_sphere), v("interior_coordination", p.interior_coordination);
}

/// The checkpoint's "run" section: the configuration it was written for (TOML), the run state, the
/// shear rows, the snapshot times, the rotations and profile at the start of shear, and whether the
/// membrane's sections follow the engine's.
template <class V, class C, class S, class Rows, class T, class Rot, class P, class B>
void run_section_fields(V& v, C& config, S& state, Rows& rows, T& pvd_times, Rot& rot0, P& profile0, B& has_membrane) {
  v("config", config), v("state", state), v("shear_rows", rows), v("pvd_times", pvd_times), v("rot0", rot0);
  v("profile0", profile0), v("has_membrane", has_membrane);
}

/// The saved sample's "sample" section (the engine's sections follow): the sample settings'
/// fingerprint, the wall indices, the height and the generation's step count.
template <class V, class F, class S> void sample_section_fields(V& v, F& fingerprint, S& st) {
  v("fingerprint", fingerprint), v("w_bot", st.w_bot), v("w_top", st.w_top), v("w_cyl", st.w_cyl);
  v("h0", st.h0), v("gen_steps", st.gen_steps);
}

}  // namespace dem::scenarios
