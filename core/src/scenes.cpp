// Ready-made particle arrangements (lattices with seeded polydisperse radii).
#include "dem/core/scenes.hpp"
#include <algorithm>
#include <cmath>
#include <numbers>
#include "dem/core/rng.hpp"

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

std::vector<ParticleSpec> lattice_spheres_in_cylinder(std::size_t n, Real d_min, Real d_max, Real r_cyl,
                                                      Real z_lo, Real z_hi, Real gap, std::uint64_t seed,
                                                      const ParticleSpec& material) {
  if (!(d_min > 0) || !(d_max >= d_min)) throw InvalidInput("lattice_spheres_in_cylinder: need 0 < d_min <= d_max");
  const Real a = d_max * gap;
  const Real r_in = r_cyl - 0.5 * d_max - 0.05 * a;
  std::vector<ParticleSpec> out;
  // Layer by layer, so the work is proportional to n, not to the height allowed.
  for (Real z = z_lo + 0.5 * a; z <= z_hi - 0.5 * a && out.size() < n; z += a)
    for (Real y = -r_cyl + 0.5 * a; y <= r_cyl - 0.5 * a && out.size() < n; y += a)
      for (Real x = -r_cyl + 0.5 * a; x <= r_cyl - 0.5 * a && out.size() < n; x += a) {
        if (std::hypot(x, y) > r_in) continue;
        ParticleSpec s = material;
        const std::uint64_t k = out.size();
        s.radius = 0.5 * (d_min + (d_max - d_min) * uniform01(seed, 1, k));
        s.x = x + 0.05 * a * (uniform01(seed, 2, k) - 0.5);
        s.y = y + 0.05 * a * (uniform01(seed, 3, k) - 0.5);
        s.z = z;
        out.push_back(s);
      }
  return out;
}

CylinderSample prepare_cylinder_sample(Simulation& sim, const CylinderSampleSpec& sp) {
  if (sp.n_particles == 0 || !(sp.d_min > 0) || !(sp.d_max >= sp.d_min) || !(sp.radius > 2 * sp.d_max) ||
      !(sp.porosity > 0 && sp.porosity < 1))
    throw InvalidInput("prepare_cylinder_sample: need n > 0, 0 < d_min <= d_max < radius / 2, porosity in (0, 1)");
  CylinderSample out;
  ParticleSpec mat;
  mat.density = sp.density, mat.k_n = sp.k_n, mat.k_s = sp.k_s, mat.mu = sp.mu_generation, mat.group = sp.group;
  const Real mean_d3 = (std::pow(sp.d_max, 4) - std::pow(sp.d_min, 4)) / (4 * std::max(sp.d_max - sp.d_min, 1e-300));
  const Real d3 = sp.d_max > sp.d_min ? mean_d3 : sp.d_min * sp.d_min * sp.d_min;
  const Real area = std::numbers::pi * sp.radius * sp.radius;
  const Real s0 = 0.7;
  // Lattice spacing for the target solid fraction at full size, compensating the lattice being
  // confined to r <= r_in (centres keep clear of the wall at 70 % size): the outer annulus fills as
  // the spheres grow. A slightly over-dense start jams; the servo then relaxes it to the target.
  const Real r_in = sp.radius - 0.5 * s0 * sp.d_max;
  const Real spacing = std::cbrt(std::numbers::pi / 6 * d3 * (r_in * r_in) / (sp.radius * sp.radius) / (1 - sp.porosity));
  auto specs = lattice_spheres_in_cylinder(sp.n_particles, s0 * sp.d_min, s0 * sp.d_max, sp.radius, 0.0, 1e3,
                                           std::max(Real(1.0), spacing / (s0 * sp.d_max)), sp.seed, mat);
  sim.add_particles(specs);
  Real z_top = 0;
  for (const auto& q : specs) z_top = std::max(z_top, q.z + q.radius / s0);
  out.bottom = sim.add_disc({0, 0, 0}, {0, 0, 1}, sp.radius, sp.wall_k, sp.wall_k, 0.0, "bottom platen");
  out.top = sim.add_disc({0, 0, z_top}, {0, 0, -1}, sp.radius, sp.wall_k, sp.wall_k, 0.0, "top platen");
  out.cylinder = sim.add_cylinder({0, 0, 0}, {0, 0, 1}, sp.radius, sp.wall_k, sp.wall_k, 0.0, "cylinder");
  SimParams prm = sim.params();
  prm.local_damping = 0.7;
  prm.dt = 0.8 * sim.nominal_timestep(6);
  sim.set_params(prm);
  const std::uint64_t step0 = sim.step_count();
  const int n_growth = 50;
  const Real f = std::pow(1.0 / s0, 1.0 / n_growth);
  for (int g = 0; g < n_growth; ++g) {
    grow_radii(sim, f);
    sim.run(400);
  }
  prm.dt = 0.8 * std::min(sim.nominal_timestep(6), sim.critical_timestep());
  sim.set_params(prm);
  // Consolidate: the top platen moves down, slowing as the stress approaches the target (a
  // velocity servo, physics.md §4.9, with the gain from the platen's contact stiffness).
  // The servo updates every step (its gain is per step): converged when both platens hold the
  // target within 2 % for 200 consecutive steps.
  int settled = 0;
  for (std::uint64_t it = 0; it < sp.max_consolidation_steps && settled < 200; ++it) {
    const Real sig_top = sim.wall_props(out.top).force[2] / area;
    const Real sig_bot = -sim.wall_props(out.bottom).force[2] / area;
    const bool ok = std::fabs(sig_top - sp.target_stress) < 0.02 * sp.target_stress &&
                    std::fabs(sig_bot - sp.target_stress) < 0.02 * sp.target_stress;
    settled = ok ? settled + 1 : 0;
    const Real k_sum = std::max(sim.wall_props(out.top).sum_k_n, sp.k_n);
    Real v = 0.5 * area * (sp.target_stress - sig_top) / (k_sum * prm.dt);
    v = std::clamp(v, Real(-0.2), Real(0.2));
    sim.set_wall_velocity(out.top, {0, 0, -v});
    sim.step();
  }
  sim.set_wall_velocity(out.top, {0, 0, 0});
  ParticleStore& ps = sim.particles();
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.group[i] == sp.group) ps.mu[i] = sp.mu;
  sim.request_rebuild();  // pair friction is set at rebuild
  sim.run(200);
  out.height = sim.wall(out.top).pz - sim.wall(out.bottom).pz;
  out.steps = sim.step_count() - step0;
  return out;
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
