// docs/model.md §6 cases 10 and 11: central-difference stability of a 1-D chain at 0.95 and 1.05 of
// sqrt(m/k), the estimator's margin, and the wave speed c = a sqrt(k/m).
#include <catch2/catch.hpp>
#include <cmath>
#include "dem/core/rng.hpp"
#include "support/scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {
constexpr Real kR = 1.5e-3, kKn = 2e7;  // series K = 1e7 per contact
constexpr Real kPre = 2e-6;             // pre-compression overlap keeps every contact closed

// A chain of n balls along x with fixed end balls; interior balls free, rotation off.
Simulation make_chain(int n, Real dt, Real& spacing) {
  SimParams p = exact_params(dt);
  p.has_rotation = false;
  p.skin = 1e-5;
  Simulation sim(p);
  spacing = 2 * kR - kPre;
  std::vector<ParticleSpec> v;
  for (int i = 0; i < n; ++i) {
    auto s = sphere(i * spacing, 0, 0, kR, kKn, 0.0, 0.0);
    if (i == 0 || i == n - 1) s.flags = kFixedTranslation | kFixedRotation;
    v.push_back(s);
  }
  sim.add_particles(v);
  return sim;
}

Real chain_kinetic(const Simulation& sim) {
  const auto& ps = sim.particles();
  Real ke = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) ke += 0.5 * ps.mass[i] * ps.vx[i] * ps.vx[i];
  return ke;
}

// Growth factor of the kinetic energy over n_steps from a random (all-modes) perturbation.
Real growth(Real factor) {
  const Real m = sphere_mass(kR), K = 0.5 * kKn;
  const Real limit = std::sqrt(m / K);
  Real a = 0;
  Simulation sim = make_chain(60, factor * limit, a);
  auto& ps = sim.particles();
  for (std::size_t i = 1; i + 1 < ps.size(); ++i) ps.vx[i] = 1e-3 * (core::uniform01(5, 0, i) - 0.5);
  const Real ke0 = chain_kinetic(sim);
  Real ke_max = 0;
  for (int s = 0; s < 2000; ++s) {
    sim.step();
    ke_max = std::max(ke_max, chain_kinetic(sim));
  }
  return ke_max / ke0;
}
}  // namespace

TEST_CASE("case 10: chain stable at 0.95 sqrt(m/k), unstable at 1.05; estimator <= 0.8 limit",
          "[validation][timestep]") {
  // Bounded: the energy of a linear stable system oscillates within a factor O(1/(1-(w dt/2)^2)).
  CHECK(growth(0.95) < 100);
  // Unstable: the top mode grows by |lambda| ~ 1.3-1.9 per step; 2000 steps give astronomic growth.
  CHECK(growth(1.05) > 1e6);
  const Real m = sphere_mass(kR), K = 0.5 * kKn;
  Real a = 0;
  Simulation sim = make_chain(60, 1e-8, a);
  sim.step();
  CHECK(sim.critical_timestep() <= 0.8 * std::sqrt(m / K));
  CHECK(sim.critical_timestep() > 0.5 * std::sqrt(m / K));  // and not wildly conservative
}

TEST_CASE("case 10b: estimator covers rotation of a frictional cluster", "[validation][timestep]") {
  SimParams p = exact_params(1e-8);
  Simulation sim(p);
  std::vector<ParticleSpec> v{sphere(0, 0, 0, 1e-3, 1e7, 1e7), sphere(1.999e-3, 0, 0, 1e-3, 1e7, 1e7),
                              sphere(0, 1.999e-3, 0, 1e-3, 1e7, 1e7)};
  sim.add_particles(v);
  sim.step();
  const Real m = sphere_mass(1e-3), I = 0.4 * m * 1e-6;
  // Ball 0 has two contacts: k_tr = 2 (K_n + K_s) = 2e7, k_rot = 2 K_s l^2.
  const Real l = 1e-3 - 0.5e-6;
  const Real expected = std::min(std::sqrt(m / 2e7), std::sqrt(I / (2 * 5e6 * l * l)));
  CHECK(sim.critical_timestep() == Approx(expected).epsilon(1e-9));
}

TEST_CASE("case 11: wave speed in a chain c = a sqrt(k/m)", "[validation][wave]") {
  const Real m = sphere_mass(kR), K = 0.5 * kKn;
  const Real dt = 0.05 * std::sqrt(m / K);
  Real a = 0;
  Simulation sim = make_chain(400, dt, a);
  auto& ps = sim.particles();
  // Drive ball 0 inward with a smooth ramp (long wavelength compared with a => little dispersion).
  const Real v_drive = 1e-3, t_ramp = 40 * std::sqrt(m / K);
  const std::size_t probe_a = 100, probe_b = 300;
  Real t_a = -1, t_b = -1;
  const Real c = a * std::sqrt(K / m);
  const auto n_steps = static_cast<int>(1.5 * (probe_b * a / c + t_ramp) / dt);
  const Real x_a0 = ps.x[ps.index_of(probe_a)], x_b0 = ps.x[ps.index_of(probe_b)];
  for (int s = 0; s < n_steps; ++s) {
    const Real t = sim.time();
    ps.vx[ps.index_of(0)] = v_drive * std::min(Real(1), t / t_ramp);
    sim.step();
    // Arrival: particle velocity reaches half the drive velocity (the ramp's mid-point).
    const Real va = ps.vx[ps.index_of(probe_a)], vb = ps.vx[ps.index_of(probe_b)];
    if (t_a < 0 && va >= 0.5 * v_drive) t_a = sim.time();
    if (t_b < 0 && vb >= 0.5 * v_drive) t_b = sim.time();
  }
  (void)x_a0, (void)x_b0;
  REQUIRE(t_a > 0);
  REQUIRE(t_b > 0);
  const Real c_meas = (probe_b - probe_a) * a / (t_b - t_a);
  CHECK(c_meas == Approx(c).epsilon(0.02));  // 2 %: residual dispersion of the discrete chain
}
