// The triaxial test's stages (pipeline.hpp): generate, assemble (bonds + membrane), confine, hold, shear.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <numbers>
#include <string>

#include "dem/core/servo.hpp"
#include "pipeline.hpp"

namespace dem::scenarios {

const char* stage_name(std::int32_t s) {
  static const char* n[] = {"generate", "confine", "hold", "shear", "done", "assemble"};
  return s >= 0 && s <= 5 ? n[s] : "?";
}

std::string RunContext::path(const std::string& rel) const {
  return (std::filesystem::path(opt.out_dir) / rel).string();
}
membrane::AreaConvention RunContext::conv() const { return sc.membrane.params.area_convention; }
double RunContext::area_ref() const {
  const double a = mem ? mem->mean_area(conv()) : 0.0;
  return a > 0 ? a : std::numbers::pi * 0.25 * sc.sample.diameter * sc.sample.diameter;
}
double RunContext::axial_strain() const {
  const double h = sim.wall(st.w_top).pz - sim.wall(st.w_bot).pz;
  return st.h_s > 0 ? (st.h_s - h) / st.h_s : 0.0;
}
void RunContext::end_progress_line() {
  if (progress_line_open) std::fputc('\n', stderr), progress_line_open = false;
}

namespace {

/// The [sample] contact-law keys onto the engine (docs/model.md §4.14, §4.15): Tsuji dashpots when
/// restitution < 1, rolling resistance when rolling_friction > 0.
void apply_contact_law(const Scenario::Sample& m, core::SimParams& p) {
  const bool hertz = m.contact_law == ContactLawChoice::hertz_mindlin;
  p.contact_law = hertz ? core::ContactLawKind::hertz_mindlin : core::ContactLawKind::linear;
  p.hertz_mindlin = {m.youngs_modulus, m.poisson_ratio, m.restitution};
  p.has_viscous = hertz && m.restitution < 1;
  p.rolling = {m.rolling_friction, m.rolling_damping};
}

core::CylinderSampleSpec sample_spec(const Scenario& sc) {
  const auto& m = sc.sample;
  core::CylinderSampleSpec spec;
  spec.n_particles = particle_count(m);
  spec.d_min = m.d_min, spec.d_max = m.d_max, spec.radius = 0.5 * m.diameter, spec.porosity = m.porosity;
  spec.density = m.density, spec.k_n = m.kn, spec.k_s = m.ks, spec.mu = m.friction;
  spec.wall_k = sc.platens.kn;
  spec.target_stress = m.consolidation_stress;
  spec.max_consolidation_steps = m.max_consolidation_steps;
  spec.seed = sc.seed;
  spec.complete_layers = m.layers == SampleLayers::complete;
  spec.start_size = m.start_size;
  spec.jitter_xyz = m.jitter == SampleJitter::xyz;
  spec.mixing_steps = m.mixing_steps;
  spec.mu_generation = m.generation_friction;
  return spec;
}

// --- generate -------------------------------------------------------------------------------------

/// Radius expansion and servo consolidation in a rigid cylinder (core/scenes.hpp), stepped by the
/// engine's own loop; ends with the height check and the saved sample.
class GenerateStage final : public Stage {
 public:
  StageId id() const override { return kGenerate; }
  bool drives_itself() const override { return true; }
  void begin(RunContext& c) override {
    const auto& m = c.sc.sample;
    const core::CylinderSampleSpec spec = sample_spec(c.sc);
    if (!c.opt.quiet)
      std::fprintf(stderr, "[generate] %zu spheres, d in [%g, %g] mm, radius expansion + servo to %g kPa\n",
                   spec.n_particles, m.d_min * 1e3, m.d_max * 1e3, m.consolidation_stress * 1e-3);
    core::SimParams p = c.sim.params();
    p.local_damping = m.damping;
    apply_contact_law(m, p);
    c.sim.set_params(p);
    c.st.gen = core::begin_cylinder_sample(c.sim, spec);
    c.st.w_bot = c.st.gen.out.bottom, c.st.w_top = c.st.gen.out.top, c.st.w_cyl = c.st.gen.out.cylinder;
  }
  bool drive(RunContext& c, const std::function<bool()>& tick) override {
    return core::continue_cylinder_sample(c.sim, sample_spec(c.sc), c.st.gen,
                                          [&](const core::CylinderSampleState&) { return tick(); });
  }
  void end(RunContext& c) override {
    const auto& m = c.sc.sample;
    const core::CylinderSample& cs = c.st.gen.out;
    c.st.h0 = cs.height, c.st.gen_steps = cs.steps;
    c.end_progress_line();
    if (const auto& g = c.st.gen; !g.consolidated())
      // the pack had not settled at the target (a loose mixed sample creeps and ends looser than a settled
      // one: docs/membrane_fidelity.md, "A consolidated mixed sample"); the confinement loads it to p anyway
      std::fprintf(stderr,
                   "[warning] generation: the consolidation stopped at its cap (sample.max_consolidation_steps = "
                   "%llu) with the platens at %.1f / %.1f kPa of sample.consolidation_stress = %.1f kPa, not settled "
                   "within 5 %% of it: the pack was still moving (a larger cap lets it settle)\n",
                   static_cast<unsigned long long>(m.max_consolidation_steps), g.sig_top * 1e-3, g.sig_bot * 1e-3,
                   m.consolidation_stress * 1e-3);
    if (!(std::fabs(cs.height - m.height) <= kHeightTolerance * m.height)) {
      const auto& ps = c.sim.particles();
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
    c.save_sample();
  }
  double progress(const RunContext& c, std::string& text) const override {
    const auto& g = c.st.gen;
    const double mixing = static_cast<double>(c.sc.sample.mixing_steps);
    const double total = mixing + 50.0 * 400 + static_cast<double>(c.sc.sample.max_consolidation_steps) + 200;
    char buf[200];
    if (g.phase == core::CylinderSampleState::growth && g.mixing_done < c.sc.sample.mixing_steps)
      std::snprintf(buf, sizeof buf, "free flight %llu/%llu steps", static_cast<unsigned long long>(g.mixing_done),
                    static_cast<unsigned long long>(c.sc.sample.mixing_steps));
    else if (g.phase == core::CylinderSampleState::growth)
      std::snprintf(buf, sizeof buf, "radius growth %d/50", g.growth_done);
    else if (g.phase == core::CylinderSampleState::consolidation)
      std::snprintf(buf, sizeof buf, "consolidation, platens at %.1f / %.1f kPa (target %.1f)", g.sig_top * 1e-3,
                    g.sig_bot * 1e-3, c.sc.sample.consolidation_stress * 1e-3);
    else std::snprintf(buf, sizeof buf, "relaxation");
    text = buf;
    return (static_cast<double>(g.mixing_done) + g.growth_done * 400.0 + g.growth_steps +
            static_cast<double>(g.consolidation_steps) + static_cast<double>(g.relaxation_steps)) /
           total;
  }
};

// --- assemble -------------------------------------------------------------------------------------

/// Bonds the sample, gives the platens their material, replaces the rigid cylinder by the membrane and
/// scales the densities (the fast preset); takes no steps of its own (one set-up step for dt).
class AssembleStage final : public Stage {
 public:
  StageId id() const override { return kAssemble; }
  bool instant(const RunContext&) const override { return true; }
  double progress(const RunContext&, std::string& text) const override {
    text = "assembling";
    return 1;
  }
  void begin(RunContext& c) override {
    const Scenario& sc = c.sc;
    auto& sim = c.sim;
    auto& ps = sim.particles();
    c.st.n_sample = ps.size();
    {
      core::SimParams p = sim.params();
      p.local_damping = sc.sample.damping;
      p.check_timestep = true;
      sim.set_params(p);
    }
    if (sc.bonds.enabled) {
      core::ParallelBondParams bp;
      bp.r_bar = sc.bonds.radius, bp.k_n_bar = sc.bonds.kn, bp.k_s_bar = sc.bonds.ks;
      bp.sigma_c = sc.bonds.normal_strength, bp.tau_c = sc.bonds.shear_strength;
      bp.strength_cov = sc.bonds.strength_scatter;
      bp.strength_seed = sc.bonds.scatter_seed;
      const std::size_t first = c.bonds.size();
      c.st.bonds_initial = c.bonds.install_parallel_bonds(0, 0, 1e-6, bp);
      if (sc.bonds.end_zone > 0 && sc.bonds.end_strength_factor != 1.0) {
        // Capped ends: the bonds centred within end_zone of a platen face, stronger by the factor.
        const double z_bot = sim.wall(c.st.w_bot).pz, z_top = sim.wall(c.st.w_top).pz;
        std::size_t n_capped = 0;
        for (std::size_t b = first; b < c.bonds.size(); ++b) {
          const double zc = 0.5 * (ps.z[ps.index_of(c.bonds.id_a[b])] + ps.z[ps.index_of(c.bonds.id_b[b])]);
          if (zc - z_bot <= sc.bonds.end_zone || z_top - zc <= sc.bonds.end_zone) {
            c.bonds.strength_n[b] *= sc.bonds.end_strength_factor;
            c.bonds.strength_s[b] *= sc.bonds.end_strength_factor;
            ++n_capped;
          }
        }
        if (!c.opt.quiet)
          std::fprintf(stderr, "[bond] %zu bonds within %.3g mm of a platen face: strengths x %g (capped ends)\n",
                       n_capped, 1e3 * sc.bonds.end_zone, sc.bonds.end_strength_factor);
      }
      if (!c.opt.quiet)
        std::fprintf(stderr, "[bond] %llu parallel bonds at the sample contacts\n",
                     static_cast<unsigned long long>(c.st.bonds_initial));
    }
    // The platens' shear stiffness and friction from [platens] (the sample was generated on
    // frictionless platens of stiffness platens.kn). Before the membrane, whose skirts take the
    // platens' stiffness.
    for (const std::size_t w : {c.st.w_bot, c.st.w_top})
      sim.set_wall_material(w, sc.platens.kn, sc.platens.ks, sc.platens.friction);
    membrane::MembraneGeometry g;
    g.r_sample = 0.5 * sc.sample.diameter, g.d_min = sc.sample.d_min;
    g.bottom_wall = c.st.w_bot, g.top_wall = c.st.w_top;
    // The [membrane] keys are the engine's parameters but the stiffness: the rule (kn = 0) k_m = 400 p d_m
    // (README "Membrane stiffness rule"); ks = 0: = kn.
    const auto& m = sc.membrane;
    membrane::MembraneParams mp = m.params;
    const double k_rule = 400.0 * sc.loading.confining_pressure * mp.diameter_ratio * sc.sample.d_min;
    mp.k_n = m.kn > 0 ? m.kn : k_rule;
    mp.k_s = m.ks > 0 ? m.ks : mp.k_n;
    c.mem = std::make_unique<membrane::Membrane>(sim, c.bonds, g, mp);
    c.st.n_membrane = c.mem->n_balls();
    sim.remove_wall(c.st.w_cyl);
    if (sc.platens.seal) {  // sample spheres (group 0) see the platen faces as planes
      sim.set_wall_plane_group(c.st.w_bot, 0);
      sim.set_wall_plane_group(c.st.w_top, 0);
    }
    // Density scaling (the fast preset): every mass and inertia times f, so dt grows by sqrt(f).
    if (sc.numerics.density_scaling != 1.0) {
      for (std::size_t i = 0; i < ps.size(); ++i) {
        ps.density[i] *= sc.numerics.density_scaling;
        ps.update_mass(i);
      }
    }
    c.st.p_applied = sc.sample.consolidation_stress;
    c.mem->set_pressure(c.st.p_applied);
    // dt from the current contacts and bonds plus the nominal estimate (the membrane balls have no
    // contacts yet), then again once the membrane contacts exist.
    sim.set_timestep(sc.numerics.timestep_safety * std::min(sim.nominal_timestep(6), sim.critical_timestep()));
    sim.step();
    const double crit = sim.critical_timestep();
    sim.set_timestep(sc.numerics.timestep_safety * std::min(sim.nominal_timestep(6), crit));
    if (!c.opt.quiet)
      std::fprintf(stderr, "[membrane] %zu x %zu balls (d = %.3f mm), dt = %.3g s%s\n", c.mem->grid().rows,
                   c.mem->grid().cols, 2e3 * c.mem->ball_radius0(), sim.params().dt,
                   sc.numerics.density_scaling != 1.0 ? " (density scaled)" : "");
  }
};

// --- the loaded stages ----------------------------------------------------------------------------

/// D13: local damping against the axial velocity field the platens impose (linear between them),
/// optionally plus the sleeve's uniform radial expansion, or against absolute velocity.
void apply_damping_frame(RunContext& c) {
  const DampingFrame f = c.sc.numerics.damping_frame;
  if (f == DampingFrame::affine || f == DampingFrame::affine_radial) {
    const auto& wb = c.sim.wall(c.st.w_bot);
    const auto& wt = c.sim.wall(c.st.w_top);
    const double h = wt.pz - wb.pz;
    const double dvz = h > 0 ? (wt.vz - wb.vz) / h : 0.0;
    const double dvr = f == DampingFrame::affine_radial && c.mem ? c.mem->radial_strain_rate() : 0.0;
    c.sim.set_damping_frame(wb.vz - dvz * wb.pz, dvz, dvr);
  } else {
    c.sim.set_damping_frame(0, 0);
  }
}

/// Isotropic loading with the membrane pressure p_applied and the platen servo on the same stress:
/// one servo per platen (D15: both; the paper: the top only). The wall force is one platen move old
/// (forces are evaluated before the walls move): the servo adds the stress of that move, so it
/// converges monotonically at alpha_s = 0.5 (core/servo.hpp).
void isotropic_control(RunContext& c, double pressure_fraction) {
  const double p = c.sc.loading.confining_pressure, p0 = c.sc.sample.consolidation_stress;
  c.st.p_applied = p0 + (p - p0) * pressure_fraction;
  c.mem->set_pressure(c.st.p_applied);
  const double a = c.area_ref();
  core::ServoParams sp;
  // alpha_s = 0.5 for the sample's closure: with both platens servoed each closes half of it.
  const bool both = c.sc.loading.servo_platens == ServoPlatens::both;
  sp.gain_factor = both ? 0.25 : 0.5, sp.v_max = both ? 0.05 : 0.1;
  const double d_mean = 0.5 * (c.sc.sample.d_min + c.sc.sample.d_max);
  sp.fallback_k = 0.5 * c.sc.sample.kn * std::max(1.0, a / (d_mean * d_mean));
  auto servo = [&](std::size_t w, double& v_in) {
    core::ServoPlaten platen(w, sp, /*compensate_lag=*/true, v_in);
    platen.update(c.sim, c.st.p_applied, a);
    v_in = platen.velocity();
  };
  servo(c.st.w_top, c.st.servo_v);
  if (both) servo(c.st.w_bot, c.st.servo_v_bot);
  apply_damping_frame(c);
}

/// The confining pressure ramps from the consolidation stress to p over loading.confine_ramp_steps.
class ConfineStage final : public Stage {
 public:
  StageId id() const override { return kConfine; }
  void control(RunContext& c) override {
    isotropic_control(c, std::min(1.0, static_cast<double>(c.st.stage_steps + 1) /
                                           static_cast<double>(c.sc.loading.confine_ramp_steps)));
  }
  bool ended(RunContext& c, bool) override { return c.st.stage_steps >= c.sc.loading.confine_ramp_steps; }
  void end(RunContext& c) override { c.st.steps_confine = c.st.stage_steps; }
  double progress(const RunContext& c, std::string& text) const override {
    char buf[64];
    std::snprintf(buf, sizeof buf, "p = %.3f MPa", c.st.p_applied * 1e-6);
    text = buf;
    return static_cast<double>(c.st.stage_steps) / static_cast<double>(c.sc.loading.confine_ramp_steps);
  }
};

/// Mean unbalanced force of the free sample spheres over the mean contact force (docs/model.md §2.3).
double unbalanced_ratio(const core::Simulation& sim) {
  const auto& ps = sim.particles();
  const auto& pl = sim.pairs();
  double sum_fc = 0, sum_fu = 0;
  std::size_t n_fc = 0, n_free = 0;
  for (std::size_t k = 0; k < pl.size(); ++k)
    if (pl.overlap[k] >= 0) {
      sum_fc += std::sqrt(pl.f_x[k] * pl.f_x[k] + pl.f_y[k] * pl.f_y[k] + pl.f_z[k] * pl.f_z[k]);
      ++n_fc;
    }
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.free_t[i] > 0 && ps.group[i] == 0) {
      sum_fu += std::sqrt(ps.fx[i] * ps.fx[i] + ps.fy[i] * ps.fy[i] + ps.fz[i] * ps.fz[i]);
      ++n_free;
    }
  return n_fc > 0 && n_free > 0 ? (sum_fu / static_cast<double>(n_free)) / (sum_fc / static_cast<double>(n_fc)) : 0.0;
}

/// Holds p until equilibrium (unbalanced ratio and the platen stress within 1 % of p), tested at the
/// health-check steps, or until loading.max_hold_steps.
class HoldStage final : public Stage {
 public:
  StageId id() const override { return kHold; }
  bool instant(const RunContext& c) const override { return c.sc.loading.max_hold_steps == 0; }
  void control(RunContext& c) override { isotropic_control(c, 1.0); }
  bool ended(RunContext& c, bool check_step) override {
    if (!check_step) return false;
    const double zb = c.sim.wall(c.st.w_bot).pz, zt = c.sim.wall(c.st.w_top).pz, h = zt - zb;
    const double a = h > 0 ? c.mem->volume(c.conv()) / h : c.area_ref();
    const double sig_zz = c.sim.wall_props(c.st.w_top).force[2] / a;
    const double p = c.sc.loading.confining_pressure;
    const bool eq = unbalanced_ratio(c.sim) < c.sc.loading.equilibrium_ratio && std::fabs(sig_zz - p) < 0.01 * p;
    return eq || c.st.stage_steps >= c.sc.loading.max_hold_steps;
  }
  void end(RunContext& c) override { c.st.steps_hold = c.st.stage_steps; }
  double progress(const RunContext& c, std::string& text) const override {
    text = "hold " + std::to_string(c.st.stage_steps) + " steps";
    return c.sc.loading.max_hold_steps
               ? static_cast<double>(c.st.stage_steps) / static_cast<double>(c.sc.loading.max_hold_steps)
               : 1;
  }
};

/// Strain-controlled shear: the top platen moves down at loading.platen_velocity (ramped over
/// loading.ramp_steps), the bottom one is fixed (or, loading.shear_platens = "both", each moves toward
/// the middle at half of it), the membrane keeps p; ends at the target strain.
class ShearStage final : public Stage {
 public:
  StageId id() const override { return kShear; }
  void begin(RunContext& c) override {
    auto& st = c.st;
    st.h_s = c.sim.wall(st.w_top).pz - c.sim.wall(st.w_bot).pz;
    c.mem->update_geometry();
    st.v_s = c.mem->volume(c.conv());
    st.v_s_inner = c.mem->volume(membrane::AreaConvention::inner);
    st.bonds_broken_confine = st.bonds_initial - c.bonds.n_intact(core::BondKind::parallel);
    st.dt_shear = c.sim.params().dt;
    c.rot0 = rotation_by_id(c.sim.particles());
    {  // the sample's profile at the start of shear (D15): per tenth of the height
      const double zb = c.sim.wall(st.w_bot).pz, zt = c.sim.wall(st.w_top).pz;
      const double area = st.h_s > 0 ? st.v_s_inner / st.h_s : c.area_ref();
      const auto prof = sample_profile(c.sim, &c.bonds, 0, zb, zt, area, 10);
      c.profile0 = profile_spread(prof);
      std::string csv = "slice,z_lo,z_hi,n_spheres,solid_fraction,coordination,bonds_per_sphere\n";
      for (std::size_t k = 0; k < prof.size(); ++k)
        csv += std::to_string(k) + "," + fmt(prof[k].z_lo) + "," + fmt(prof[k].z_hi) + "," +
               std::to_string(prof[k].n_spheres) + "," + fmt(prof[k].solid_fraction) + "," + fmt(prof[k].coordination) +
               "," + fmt(prof[k].bonds_per_sphere) + "\n";
      write_text_atomic(c.path("profile_start_of_shear.csv"), csv);
    }
    c.sim.set_wall_velocity(st.w_top, {0, 0, 0});
    c.sim.set_wall_velocity(st.w_bot, {0, 0, 0});  // bottom fixed in shear (unless shear_platens = both)
    st.servo_v = st.servo_v_bot = 0;
    st.next_snapshot = 0;
    if (!c.opt.quiet) {
      c.end_progress_line();
      std::fprintf(stderr, "[shear] start: H = %.3f mm, V = %.4g m^3, %llu bonds broken during confinement\n",
                   st.h_s * 1e3, st.v_s, static_cast<unsigned long long>(st.bonds_broken_confine));
    }
  }
  void control(RunContext& c) override {
    const double f =
        std::min(1.0, static_cast<double>(c.st.stage_steps + 1) / static_cast<double>(c.sc.loading.ramp_steps));
    const bool both = c.sc.loading.shear_platens == ShearPlatens::both;
    const double v = c.sc.loading.platen_velocity * f * (both ? 0.5 : 1.0);
    c.sim.set_wall_velocity(c.st.w_top, {0, 0, -v});
    if (both) c.sim.set_wall_velocity(c.st.w_bot, {0, 0, v});
    apply_damping_frame(c);
  }
  bool ended(RunContext& c, bool) override { return c.axial_strain() >= c.sc.loading.target_axial_strain; }
  double progress(const RunContext& c, std::string& text) const override {
    char buf[64];
    std::snprintf(buf, sizeof buf, "axial strain %.2f %%", 100 * c.axial_strain());
    text = buf;
    return c.axial_strain() / c.sc.loading.target_axial_strain;
  }
};

}  // namespace

std::vector<std::unique_ptr<Stage>> make_stages() {
  std::vector<std::unique_ptr<Stage>> s;
  s.push_back(std::make_unique<GenerateStage>());
  s.push_back(std::make_unique<AssembleStage>());
  s.push_back(std::make_unique<ConfineStage>());
  s.push_back(std::make_unique<HoldStage>());
  s.push_back(std::make_unique<ShearStage>());
  return s;
}

}  // namespace dem::scenarios
