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
  prm.gravity = {0, 0, -100.0};  // scaled gravity: settles in a few thousand steps
  prm.local_damping = 0.7;
  prm.track_energy = true;
  Simulation sim(prm);
  ParticleSpec mat;
  mat.density = 2650, mat.k_n = 1e7, mat.k_s = 1e7, mat.mu = 0.5;
  const Real z_top0 = 0.25;
  auto specs = lattice_spheres_in_cylinder(opt.n_particles, d_min, d_max, r_cyl, 0.0, z_top0, 1.05, opt.seed, mat);
  sim.add_particles(specs);
  const std::size_t bottom = sim.add_disc({0, 0, 0}, {0, 0, 1}, r_cyl, 1e8, 1e8, 0.0, "bottom platen");
  const std::size_t top = sim.add_disc({0, 0, z_top0}, {0, 0, -1}, r_cyl, 1e8, 1e8, 0.0, "top platen");
  sim.add_cylinder({0, 0, 0}, {0, 0, 1}, r_cyl, 1e8, 1e8, 0.0, "cylinder");
  const Real dt = 0.8 * sim.nominal_timestep(6);
  sim.set_timestep(dt);
  const Real area = std::numbers::pi * r_cyl * r_cyl;
  if (!opt.quiet)
    std::printf("demo: %zu spheres d in [%.1f, %.1f] mm in a rigid cylinder R = %.0f mm, dt = %.3g s\n",
                sim.particles().size(), d_min * 1e3, d_max * 1e3, r_cyl * 1e3, dt);
  const auto t0 = std::chrono::steady_clock::now();
  auto report = [&](const char* stage) {
    const auto& e = sim.energy();
    const auto& tp = sim.wall_props(top);
    const auto& bp = sim.wall_props(bottom);
    if (!opt.quiet)
      std::printf("  %-9s step %7llu  t = %.4f s  contacts %6zu  KE = %.3e J  sigma_top = %9.1f Pa  "
                  "sigma_bot = %9.1f Pa\n",
                  stage, static_cast<unsigned long long>(sim.step_count()), sim.time(), sim.count_contacts(),
                  e.kinetic, tp.force[2] / area, -bp.force[2] / area);
  };
  try {
    // Settle: bring the top platen down to the packing, then let it come to rest.
    const std::uint64_t settle_steps = 20000;
    for (std::uint64_t s = 0; s < settle_steps; s += 2000) {
      sim.run(2000);
      report("settling");
    }
    // Find the top of the packing; put the top platen just above it and compress.
    Real z_max = 0;
    const auto& ps = sim.particles();
    for (std::size_t i = 0; i < ps.size(); ++i) z_max = std::max(z_max, ps.z[i] + ps.radius[i]);
    sim.remove_wall(top);
    const std::size_t top2 = sim.add_disc({0, 0, z_max}, {0, 0, -1}, r_cyl, 1e8, 1e8, 0.0, "top platen");
    const Real h0 = z_max;
    const Real v = -0.05;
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
    std::printf("demo summary: %llu steps, %llu neighbour rebuilds, %.2f s wall, %.3g particle-steps/s, "
                "final sigma_zz = %.1f Pa, max overlap/r = %.4f, energy ledger residual = %.3e J\n",
                static_cast<unsigned long long>(sim.step_count()), static_cast<unsigned long long>(sim.n_rebuilds()),
                wall, pss, sim.wall_props(top2).force[2] / area, sim.max_relative_overlap(),
                sim.energy().total());
  } catch (const NumericalError& e) {
    std::fprintf(stderr, "triax demo: numerical failure: %s\n", e.what());
    return 3;
  }
  return 0;
}

}  // namespace dem::scenarios
