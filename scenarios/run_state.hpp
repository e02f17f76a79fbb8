// The sections of a checkpoint and a saved sample beyond the engine objects (triaxial.cpp; archive
// format: core/archive.hpp): RunState, the shear rows and the start-of-shear profile, each described
// once, for writing and for reading. A new member of RunState (or ShearRow) needs its line here: a
// checkpoint written before it existed loads with the member at its default; bump kRunSectionVersion
// when the meaning of a stored member changes.
#pragma once
#include <cstdint>
#include "analysis.hpp"
#include "dem/core/archive.hpp"

namespace dem::scenarios {

inline constexpr std::uint32_t kRunSectionVersion = 1;     ///< the checkpoint's "run" section
inline constexpr std::uint32_t kSampleSectionVersion = 1;  ///< the saved sample's "sample" section

/// RunState (triaxial.cpp), member by member.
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

/// ShearRow (triaxial.cpp): one row of the shear (the summary's peak and residual values).
template <class V, class R> void shear_row_fields(V& v, R& r) {
  v("ea", r.ea), v("ev", r.ev), v("q", r.q), v("s3m", r.s3m), v("s3c", r.s3c);
}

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
