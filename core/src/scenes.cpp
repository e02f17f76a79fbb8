// Ready-made particle arrangements (lattices with seeded polydisperse radii).
#include "dem/core/scenes.hpp"
#include <algorithm>
#include <cmath>
#include <numbers>
#include "dem/core/rng.hpp"
#include "dem/core/servo.hpp"
#include "dem/kernels/detmath.hpp"

namespace dem::core {

std::vector<ParticleSpec> lattice_spheres(std::size_t n, Real d_min, Real d_max, std::array<Real, 3> lo,
                                          std::array<Real, 3> hi, Real gap, std::uint64_t seed,
                                          const ParticleSpec& material) {
  if (!(d_min > 0) || !(d_max >= d_min)) throw InvalidInput("lattice_spheres: need 0 < d_min <= d_max");
  const Real a = d_max * gap;
  std::vector<ParticleSpec> out;
  for (Real z = lo[2] + 0.5 * a; z <= hi[2] - 0.5 * a && out.size() < n; z += a)
    for (Real y = lo[1] + 0.5 * a; y <= hi[1] - 0.5 * a && out.size() < n; y += a)
      for (Real x = lo[0] + 0.5 * a; x <= hi[0] - 0.5 * a && out.size() < n; x += a) {
        ParticleSpec s = material;
        const std::uint64_t k = out.size();
        const Real d = d_min + (d_max - d_min) * uniform01(seed, 1, k);
        // Small jitter breaks the lattice symmetry so packings are generic.
        s.x = x + 0.05 * a * (uniform01(seed, 2, k) - 0.5);
        s.y = y + 0.05 * a * (uniform01(seed, 3, k) - 0.5);
        s.z = z;
        s.radius = 0.5 * d;
        out.push_back(s);
      }
  return out;
}

std::vector<ParticleSpec> lattice_spheres_in_cylinder(std::size_t n, Real d_min, Real d_max, Real r_cyl, Real z_lo,
                                                      Real z_hi, Real gap, std::uint64_t seed,
                                                      const ParticleSpec& material, Real jitter) {
  if (!(d_min > 0) || !(d_max >= d_min)) throw InvalidInput("lattice_spheres_in_cylinder: need 0 < d_min <= d_max");
  const Real a = d_max * gap;
  if (!(r_cyl < 1e7 * a) || !(z_hi - z_lo < 1e12 * a))  // the loops below would not advance (x + a == x)
    throw InvalidInput("lattice_spheres_in_cylinder: the cylinder is more than 1e7 lattice spacings wide");
  const bool xyz = jitter >= 0;
  const Real r_in = r_cyl - 0.5 * d_max - (xyz ? std::max(Real(0.05) * a, std::sqrt(Real(2)) * jitter) : 0.05 * a);
  std::vector<ParticleSpec> out;
  // Layer by layer, so the work is proportional to n, not to the height allowed.
  for (Real z = z_lo + 0.5 * a; z <= z_hi - 0.5 * a && out.size() < n; z += a)
    for (Real y = -r_cyl + 0.5 * a; y <= r_cyl - 0.5 * a && out.size() < n; y += a)
      for (Real x = -r_cyl + 0.5 * a; x <= r_cyl - 0.5 * a && out.size() < n; x += a) {
        if (std::sqrt(x * x + y * y) > r_in) continue;
        ParticleSpec s = material;
        const std::uint64_t k = out.size();
        s.radius = 0.5 * (d_min + (d_max - d_min) * uniform01(seed, 1, k));
        if (xyz) {
          s.x = x + jitter * (2 * uniform01(seed, 2, k) - 1);
          s.y = y + jitter * (2 * uniform01(seed, 3, k) - 1);
          s.z = z + jitter * (2 * uniform01(seed, 5, k) - 1);
        } else {
          s.x = x + 0.05 * a * (uniform01(seed, 2, k) - 0.5);
          s.y = y + 0.05 * a * (uniform01(seed, 3, k) - 0.5);
          s.z = z;
        }
        out.push_back(s);
      }
  return out;
}

CylinderLattice cylinder_lattice(const CylinderSampleSpec& sp, const ParticleSpec& mat, Real spacing, Real s0) {
  CylinderLattice out;
  std::vector<ParticleSpec>& specs = out.specs;
  Real& z_top = out.z_top;
  const Real gap = std::max(Real(1.0), spacing / (s0 * sp.d_max));
  // Full jitter: the most that keeps two neighbours apart, (a - s0 d_max) / 2 per axis (a = s0 d_max gap).
  const Real jitter = sp.jitter_xyz ? 0.5 * s0 * sp.d_max * (gap - 1) : Real(-1);
  if (sp.complete_layers) {
    // Points per lattice layer (the same (x, y) grid in every layer), then whole layers.
    const Real a = s0 * sp.d_max * gap;
    const std::size_t per_layer = lattice_spheres_in_cylinder(1u << 30, s0 * sp.d_min, s0 * sp.d_max, sp.radius, 0.0, a,
                                                              gap, sp.seed, mat, jitter)
                                      .size();
    if (per_layer == 0) throw InvalidInput("prepare_cylinder_sample: no lattice point fits in the cylinder");
    const std::size_t layers = (sp.n_particles + per_layer - 1) / per_layer;
    specs = lattice_spheres_in_cylinder(layers * per_layer, s0 * sp.d_min, s0 * sp.d_max, sp.radius, 0.0,
                                        (static_cast<Real>(layers) + 0.5) * a, gap, sp.seed, mat, jitter);
    if (specs.size() != layers * per_layer) throw InvalidInput("prepare_cylinder_sample: lattice layers incomplete");
    // Remove the surplus at random from the whole column (seeded: stream 4, by lattice index).
    const std::size_t surplus = specs.size() - sp.n_particles;
    if (surplus > 0) {
      std::vector<std::size_t> order(specs.size());
      for (std::size_t k = 0; k < order.size(); ++k) order[k] = k;
      std::sort(order.begin(), order.end(), [&](std::size_t u, std::size_t v) {
        const Real ku = uniform01(sp.seed, 4, u), kv = uniform01(sp.seed, 4, v);
        return ku < kv || (ku == kv && u < v);
      });
      std::vector<char> drop(specs.size(), 0);
      for (std::size_t k = 0; k < surplus; ++k) drop[order[k]] = 1;
      std::vector<ParticleSpec> kept;
      kept.reserve(sp.n_particles);
      for (std::size_t k = 0; k < specs.size(); ++k)
        if (!drop[k]) kept.push_back(specs[k]);
      specs.swap(kept);
    }
    // The same clearance above the top layer (its centres at (layers - 0.5) a) as below the bottom one.
    z_top = static_cast<Real>(layers) * a;
  } else {
    specs = lattice_spheres_in_cylinder(sp.n_particles, s0 * sp.d_min, s0 * sp.d_max, sp.radius, 0.0, 1e3, gap, sp.seed,
                                        mat, jitter);
    for (const auto& q : specs) z_top = std::max(z_top, q.z + q.radius / s0);
  }
  return out;
}

CylinderSample prepare_cylinder_sample(Simulation& sim, const CylinderSampleSpec& sp) {
  CylinderSampleState st = begin_cylinder_sample(sim, sp);
  continue_cylinder_sample(sim, sp, st);
  return st.out;
}

CylinderSampleState begin_cylinder_sample(Simulation& sim, const CylinderSampleSpec& sp) {
  if (sp.n_particles == 0 || !(sp.d_min > 0) || !(sp.d_max >= sp.d_min) || !(sp.radius > 2 * sp.d_max) ||
      !(sp.porosity > 0 && sp.porosity < 1) || !(sp.start_size > 0 && sp.start_size <= 1))
    throw InvalidInput(
        "prepare_cylinder_sample: need n > 0, 0 < d_min <= d_max < radius / 2, porosity in (0, 1), start_size in (0, 1]");
  CylinderSampleState st;
  CylinderSample& out = st.out;
  ParticleSpec mat;
  if (!(sp.density_scaling >= 1) || !std::isfinite(sp.density_scaling))
    throw InvalidInput("prepare_cylinder_sample: density_scaling must be finite, >= 1");
  mat.density = sp.density * sp.density_scaling, mat.k_n = sp.k_n, mat.k_s = sp.k_s, mat.mu = sp.mu_generation,
  mat.group = sp.group;
  const Real mean_d3 =
      (det::pow_int(sp.d_max, 4) - det::pow_int(sp.d_min, 4)) / (4 * std::max(sp.d_max - sp.d_min, 1e-300));
  const Real d3 = sp.d_max > sp.d_min ? mean_d3 : sp.d_min * sp.d_min * sp.d_min;
  const Real s0 = sp.start_size;
  // Lattice spacing for the target solid fraction at full size, compensating the lattice being
  // confined to r <= r_in (centres keep clear of the wall at 70 % size): the outer annulus fills as
  // the spheres grow. A slightly over-dense start jams; the servo then relaxes it to the target.
  const Real r_in = sp.radius - 0.5 * s0 * sp.d_max;
  const Real spacing =
      det::cbrt(std::numbers::pi / 6 * d3 * (r_in * r_in) / (sp.radius * sp.radius) / (1 - sp.porosity));
  const CylinderLattice lat = cylinder_lattice(sp, mat, spacing, s0);
  const std::vector<ParticleSpec>& specs = lat.specs;
  const Real z_top = lat.z_top;
  sim.add_particles(specs);
  out.bottom = sim.add_disc({0, 0, 0}, {0, 0, 1}, sp.radius, sp.wall_k, sp.wall_k, 0.0, "bottom platen");
  out.top = sim.add_disc({0, 0, z_top}, {0, 0, -1}, sp.radius, sp.wall_k, sp.wall_k, 0.0, "top platen");
  out.cylinder = sim.add_cylinder({0, 0, 0}, {0, 0, 1}, sp.radius, sp.wall_k, sp.wall_k, 0.0, "cylinder");
  SimParams prm = sim.params();
  prm.local_damping = 0.7;
  prm.dt = 0.8 * sim.nominal_timestep(6);
  sim.set_params(prm);
  st.step0 = sim.step_count();
  return st;
}

bool continue_cylinder_sample(Simulation& sim, const CylinderSampleSpec& sp, CylinderSampleState& st,
                              const CylinderSampleMonitor& monitor) {
  // Every loop counter and every value carried from one step to the next lives in `st`, so that the
  // preparation stops after any step (monitor) and continues bit-identically from a checkpoint.
  CylinderSample& out = st.out;
  const Real area = std::numbers::pi * sp.radius * sp.radius;
  const Real s0 = sp.start_size;  // as in begin_cylinder_sample
  SimParams prm = sim.params();
  const std::uint64_t step0 = st.step0;
  const auto stop = [&] { return monitor && !monitor(st); };
  // The platens are velocity servos toward the target stress (docs/model.md §4.9; ServoPlaten, gain
  // alpha_s = 0.9 on the platen's contact stiffness, floored at one contact's k_n) from the first growth step on, so
  // the packing never floats free of the platens (a free-floating pack would be pushed across its gaps at the servo's
  // speed limit). The wall force is one move old (forces are evaluated before walls move): the stress of that move is
  // added, so the servo converges monotonically (servo.hpp).
  // Both platens are servoed (each on its own stress), so the pack is never pushed off one of them.
  Real(&v_prev)[2] = st.v_prev;
  Real &sig_top = st.sig_top, &sig_bot = st.sig_bot;
  const Real v_max = 2.0;  // [m/s]: the affine field below strains the whole pack, so the platens may move fast
  ServoParams servo_prm;
  servo_prm.gain_factor = 0.9, servo_prm.v_max = v_max, servo_prm.fallback_k = sp.k_n, servo_prm.min_k = sp.k_n;
  auto servo = [&](std::size_t w, Real& sig, Real& vp) {
    ServoPlaten platen(w, servo_prm, /*compensate_lag=*/true, vp);
    sig = platen.update(sim, sp.target_stress, area);
    vp = platen.velocity();
  };
  // Affine compaction: the packing is strained with the platens (every free sample ball moved by the
  // platens' linear displacement field), so the stress builds through the whole height at once instead
  // of a compaction front crawling through a loose pack at the servo's pace (static stage only).
  const bool affine = true;
  auto servo_step = [&] {
    servo(out.top, sig_top, v_prev[0]);
    servo(out.bottom, sig_bot, v_prev[1]);
    if (affine) {
      ParticleStore& ps = sim.particles();
      const Real zb = sim.wall(out.bottom).pz, h = sim.wall(out.top).pz - zb;
      const Real dzb = v_prev[1] * prm.dt, dzt = -v_prev[0] * prm.dt;
      for (std::size_t i = 0; i < ps.size(); ++i)
        if (ps.group[i] == sp.group && ps.free_t[i] > 0) ps.z[i] += dzb + (ps.z[i] - zb) / h * (dzt - dzb);
    }
    sim.step();
  };
  // Free flight (spec.mixing_steps): seeded velocities at the first step, zeroed after the last.
  if (st.phase == CylinderSampleState::growth && st.growth_done == 0 && st.growth_steps == 0 &&
      st.mixing_done < sp.mixing_steps) {
    ParticleStore& ps = sim.particles();
    if (st.mixing_done == 0) {
      // capped at 2 % of the smallest start radius per step, well inside the health check's 10 %
      const Real v = std::min(3 * sp.d_max / static_cast<Real>(sp.mixing_steps), 0.01 * s0 * sp.d_min) / prm.dt;
      for (std::size_t i = 0; i < ps.size(); ++i)
        if (ps.group[i] == sp.group && ps.free_t[i] > 0) {
          const std::uint64_t k = ps.id[i];
          ps.vx[i] = v * (2 * uniform01(sp.seed, 6, k) - 1);
          ps.vy[i] = v * (2 * uniform01(sp.seed, 7, k) - 1);
          ps.vz[i] = v * (2 * uniform01(sp.seed, 8, k) - 1);
        }
    }
    for (std::uint64_t& k = st.mixing_done; k < sp.mixing_steps;) {
      sim.step();
      ++k;
      // at rest before the monitor may stop the preparation after the last flight step (a checkpoint
      // taken there resumes past this block)
      if (k == sp.mixing_steps)
        for (std::size_t i = 0; i < ps.size(); ++i)
          if (ps.group[i] == sp.group) ps.vx[i] = ps.vy[i] = ps.vz[i] = ps.wx[i] = ps.wy[i] = ps.wz[i] = 0;
      if (stop()) return false;
    }
  }
  const int n_growth = 50;
  const Real f = det::nth_root(1.0 / s0, n_growth);  // (1 / s0)^(1 / n_growth)
  for (int& g = st.growth_done; st.phase == CylinderSampleState::growth && g < n_growth; ++g, st.growth_steps = 0) {
    if (st.growth_steps == 0) grow_radii(sim, f);
    for (int& k = st.growth_steps; k < 400;) {
      servo_step();
      ++k;
      if (stop()) return false;
    }
  }
  if (st.phase == CylinderSampleState::growth) {
    prm.dt = 0.8 * std::min(sim.nominal_timestep(6), sim.critical_timestep());
    sim.set_params(prm);
    st.phase = CylinderSampleState::consolidation;
  }
  // Consolidate: converged when both platens hold the target within 5 % for 200 consecutive steps
  // (a low-friction pack keeps creeping toward its target slowly; the confinement stage that follows
  // re-equilibrates it at the test pressure anyway).
  int& settled = st.settled;
  for (std::uint64_t& it = st.consolidation_steps; st.phase == CylinderSampleState::consolidation &&
                                                   it < sp.max_consolidation_steps && settled < st.kSettledSteps;) {
    servo_step();
    const bool ok = std::fabs(sig_top - sp.target_stress) < 0.05 * sp.target_stress &&
                    std::fabs(sig_bot - sp.target_stress) < 0.05 * sp.target_stress;
    settled = ok ? settled + 1 : 0;
    ++it;
    if (stop()) return false;
  }
  if (st.phase == CylinderSampleState::consolidation) {
    sim.set_wall_velocity(out.top, {0, 0, 0});
    sim.set_wall_velocity(out.bottom, {0, 0, 0});
    ParticleStore& ps = sim.particles();
    for (std::size_t i = 0; i < ps.size(); ++i)
      if (ps.group[i] == sp.group) ps.mu[i] = sp.mu;
    if (sp.density_scaling != 1) {  // back to the real masses, at rest
      for (std::size_t i = 0; i < ps.size(); ++i) {
        if (ps.group[i] != sp.group) continue;
        ps.density[i] = sp.density;
        ps.update_mass(i);
        ps.vx[i] = ps.vy[i] = ps.vz[i] = ps.wx[i] = ps.wy[i] = ps.wz[i] = 0;
      }
      prm.dt = 0.8 * std::min(sim.nominal_timestep(6), sim.critical_timestep());
      sim.set_params(prm);
    }
    sim.request_rebuild();  // pair friction is set at rebuild
    st.phase = CylinderSampleState::relaxation;
  }
  for (std::uint64_t& k = st.relaxation_steps; st.phase == CylinderSampleState::relaxation && k < 200;) {
    sim.step();  // 200 steps (was sim.run(200): the same steps)
    ++k;
    if (stop()) return false;
  }
  out.height = sim.wall(out.top).pz - sim.wall(out.bottom).pz;
  out.steps = sim.step_count() - step0;
  st.phase = CylinderSampleState::done;
  return true;
}

void grow_radii(Simulation& sim, Real factor) {
  if (!(factor > 0) || !std::isfinite(factor)) throw InvalidInput("grow_radii: factor must be finite, > 0");
  ParticleStore& ps = sim.particles();
  for (const Block& b : ps.blocks()) {
    if (!b.is_sortable) continue;
    for (std::size_t i = b.begin; i < b.end; ++i)
      if (ps.free_t[i] > 0) ps.set_radius_keep_momentum(i, ps.radius[i] * factor);
  }
  sim.request_rebuild();
}

}  // namespace dem::core
