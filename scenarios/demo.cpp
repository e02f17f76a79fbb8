// The engine demo scene (until the triaxial pipeline exists, `make run` runs this).
#include "demo.hpp"
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numbers>
#include "dem/core/scenes.hpp"
#include "dem/core/simulation.hpp"

namespace dem::scenarios {

int run_demo(const DemoOptions& opt) {
  using namespace dem::core;
  const Real r_cyl = 0.025, d_min = 0.002, d_max = 0.004;
  SimParams prm;
  prm.skin = 2e-4;
  prm.local_damping = 0.7;
  prm.track_energy = true;
  Simulation sim(prm);
  ParticleSpec mat;
  mat.density = 2650, mat.k_n = 1e7, mat.k_s = 1e7, mat.mu = 0.5;
  // Radius expansion (docs/model.md §4.13): spheres start on a lattice at 70 % of their final radius,
  // sized so the final packing fills the cylinder to porosity ~0.4, then grow to full size.
  const Real mean_d3 = (dem::det::pow_int(d_max, 4) - dem::det::pow_int(d_min, 4)) / (4 * (d_max - d_min));
  const Real solid = static_cast<Real>(opt.n_particles) * std::numbers::pi / 6 * mean_d3;
  const Real height = solid / (0.6 * std::numbers::pi * r_cyl * r_cyl);
  const Real spacing = dem::det::cbrt(std::numbers::pi * r_cyl * r_cyl * height / static_cast<Real>(opt.n_particles));
  const Real s0 = 0.7;
  auto specs = lattice_spheres_in_cylinder(opt.n_particles, s0 * d_min, s0 * d_max, r_cyl, 0.0, 1.5 * height,
                                           spacing / (s0 * d_max), opt.seed, mat);
  sim.add_particles(specs);
  const std::size_t bottom = sim.add_disc({0, 0, 0}, {0, 0, 1}, r_cyl, 1e8, 1e8, 0.0, "bottom platen");
  Real z_top0 = 0;
  for (const auto& sp : specs) z_top0 = std::max(z_top0, sp.z + sp.radius / s0);
  const std::size_t top = sim.add_disc({0, 0, z_top0}, {0, 0, -1}, r_cyl, 1e8, 1e8, 0.0, "top platen");
  sim.add_cylinder({0, 0, 0}, {0, 0, 1}, r_cyl, 1e8, 1e8, 0.0, "cylinder");
  Real dt = 0.8 * sim.nominal_timestep(6);
  sim.set_timestep(dt);
  const Real area = std::numbers::pi * r_cyl * r_cyl;
  if (!opt.quiet)
    std::printf("demo: %zu spheres d in [%.1f, %.1f] mm in a rigid cylinder R = %.0f mm, dt = %.3g s\n",
                sim.particles().size(), d_min * 1e3, d_max * 1e3, r_cyl * 1e3, dt);
  const auto t0 = std::chrono::steady_clock::now();
  auto report = [&](const char* stage) {
    const auto& e = sim.energy();
    const Real h = sim.wall(top).pz;
    const auto& tp = sim.wall_props(top);
    const auto& bp = sim.wall_props(bottom);
    if (!opt.quiet)
      std::printf(
          "  %-9s step %7llu  t = %.4f s  H = %.2f mm  contacts %6zu  KE = %.3e J  sigma_top = %9.1f Pa  "
          "sigma_bot = %9.1f Pa\n",
          stage, static_cast<unsigned long long>(sim.step_count()), sim.time(), h * 1e3, sim.count_contacts(),
          e.kinetic, tp.force[2] / area, -bp.force[2] / area);
  };
  try {
    // Grow radii in 50 increments to full size, relaxing 400 steps after each (radius expansion).
    const int n_growth = 50;
    const Real f = dem::det::nth_root(1.0 / s0, n_growth);
    for (int g = 0; g < n_growth; ++g) {
      grow_radii(sim, f);
      sim.run(400);
      if ((g + 1) % 10 == 0) report("expanding");
    }
    // Relax until the packing is at rest (kinetic energy per sphere < 1e-10 J) or 60k steps.
    for (int s = 0; s < 30; ++s) {
      sim.run(2000);
      if (sim.energy().kinetic < 1e-10 * static_cast<Real>(sim.particles().size())) break;
    }
    report("relaxed");
    // Consolidate: bring the top platen down until the bottom platen carries 20 kPa.
    dt = 0.8 * std::min(sim.nominal_timestep(6), sim.critical_timestep());
    sim.set_timestep(dt);
    const std::size_t top2 = top;
    sim.set_wall_velocity(top2, {0, 0, -0.2});
    for (int s = 0; s < 400 && -sim.wall_props(bottom).force[2] / area < 2e4; ++s) {
      sim.run(500);
      if (s % 40 == 39) report("consolid.");
    }
    report("consolid.");
    const Real h0 = sim.wall(top2).pz;
    const auto& ps = sim.particles();
    const Real v = -0.2;
    sim.set_wall_velocity(top2, {0, 0, v});
    const auto n_comp = static_cast<std::uint64_t>(opt.compress_strain * h0 / (std::fabs(v) * dt));
    for (std::uint64_t s = 0; s < n_comp; s += n_comp / 5 + 1) {
      sim.run(std::min<std::uint64_t>(n_comp / 5 + 1, n_comp - s));
      const auto& tp = sim.wall_props(top2);
      if (!opt.quiet)
        std::printf("  compress  step %7llu  axial strain %.4f  sigma_zz(top) = %10.1f Pa  contacts %6zu\n",
                    static_cast<unsigned long long>(sim.step_count()), (h0 - sim.wall(top2).pz) / h0,
                    tp.force[2] / area, sim.count_contacts());
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const double pss = static_cast<double>(sim.step_count()) * static_cast<double>(ps.size()) / wall;
    std::printf(
        "demo summary: %zu spheres, %llu steps, %llu neighbour rebuilds, %.2f s wall, %.3g particle-steps/s, "
        "final sigma_zz = %.1f Pa, contacts %zu (Z = %.2f), max overlap/r = %.4f\n",
        ps.size(), static_cast<unsigned long long>(sim.step_count()), static_cast<unsigned long long>(sim.n_rebuilds()),
        wall, pss, sim.wall_props(top2).force[2] / area, sim.count_contacts(),
        2.0 * static_cast<double>(sim.count_contacts()) / static_cast<double>(ps.size()), sim.max_relative_overlap());
  } catch (const NumericalError& e) {
    std::fprintf(stderr, "triax demo: numerical failure: %s\n", e.what());
    return 3;
  }
  return 0;
}

}  // namespace dem::scenarios
