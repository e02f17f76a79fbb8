// Small scenes for tests: two spheres, chains, random packings (configuration only).
#pragma once
#include <cmath>
#include <numbers>
#include <vector>
#include "dem/core/scenes.hpp"
#include "dem/core/simulation.hpp"

namespace dem::test {
using namespace dem::core;

inline ParticleSpec sphere(Real x, Real y, Real z, Real r, Real k_n = 1e7, Real k_s = 1e7, Real mu = 0.5,
                           Real rho = 2650) {
  ParticleSpec s;
  s.x = x, s.y = y, s.z = z, s.radius = r, s.density = rho, s.k_n = k_n, s.k_s = k_s, s.mu = mu;
  return s;
}

inline Real sphere_mass(Real r, Real rho = 2650) { return rho * 4.0 / 3.0 * std::numbers::pi * r * r * r; }

/// Parameters for exact-physics tests: no damping, fixed dt, no timestep check.
inline SimParams exact_params(Real dt) {
  SimParams p;
  p.dt = dt;
  p.local_damping = 0;
  p.skin = 1e-4;
  p.check_timestep = false;
  return p;
}

/// A random loose packing of n spheres in a box, settled briefly under gravity; deterministic.
inline void add_random_packing(Simulation& sim, std::size_t n, Real d_min, Real d_max, std::uint64_t seed,
                               Real mu = 0.5) {
  ParticleSpec mat;
  mat.density = 2650, mat.k_n = 1e6, mat.k_s = 1e6, mat.mu = mu;
  const Real side = std::cbrt(static_cast<Real>(n)) * d_max * 1.02 + d_max;
  auto specs = lattice_spheres(n, d_min, d_max, {0, 0, 0}, {side, side, 10 * side}, 1.02, seed, mat);
  sim.add_particles(specs);
  sim.add_plane({0, 0, 0}, {0, 0, 1}, 1e6, 1e6, mu, "floor");
  sim.add_plane({0, 0, 0}, {1, 0, 0}, 1e6, 1e6, mu, "x0");
  sim.add_plane({side, 0, 0}, {-1, 0, 0}, 1e6, 1e6, mu, "x1");
  sim.add_plane({0, 0, 0}, {0, 1, 0}, 1e6, 1e6, mu, "y0");
  sim.add_plane({0, side, 0}, {0, -1, 0}, 1e6, 1e6, mu, "y1");
}

}  // namespace dem::test
