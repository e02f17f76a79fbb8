// Energy ledger: an undamped elastic packing conserves kinetic + elastic energy; with friction and
// damping the ledger (kinetic + elastic + dissipated - work in) stays constant.
#include <catch2/catch.hpp>
#include <cmath>
#include "support/scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {
struct Drift {
  Real max_dev = 0, scale = 0;
};
// Runs 1e4 steps of a compacted packing in a box; returns the max deviation of the ledger total
// from its value at the start, and the largest kinetic + elastic energy seen (the scale).
Drift run_ledger(Real mu, Real damping, Real gravity, Real dt_factor) {
  SimParams p;
  p.dt = 1e-6;
  p.gravity = {0, 0, -1000};
  p.skin = 2e-4;
  p.check_timestep = false;
  Simulation sim(p);
  add_random_packing(sim, 500, 0.002, 0.003, 21, mu);
  sim.run(4000);  // settle into a dense, contact-rich state
  SimParams q = p;
  q.local_damping = damping;
  q.gravity = {0, 0, gravity};
  q.track_energy = true;
  q.dt = dt_factor * sim.critical_timestep();
  sim.set_params(q);
  // Shake it: give every ball a random velocity so energy flows between kinetic and elastic.
  auto& ps = sim.particles();
  for (std::size_t i = 0; i < ps.size(); ++i) {
    ps.vx[i] = 0.05 * std::sin(1.0 + static_cast<Real>(ps.id[i]));
    ps.vy[i] = 0.05 * std::cos(2.0 + static_cast<Real>(ps.id[i]));
  }
  sim.step();
  const Real e0 = sim.energy().total();
  Drift d;
  for (int s = 0; s < 10000; ++s) {
    sim.step();
    d.max_dev = std::max(d.max_dev, std::fabs(sim.energy().total() - e0));
    d.scale = std::max(d.scale, sim.energy().kinetic + sim.energy().elastic);
  }
  return d;
}
}  // namespace

TEST_CASE("undamped frictionless elastic packing conserves energy over 1e4 steps", "[validation][energy]") {
  const auto d = run_ledger(0.0, 0.0, 0.0, 0.2);
  INFO("max |dE| = " << d.max_dev << " J, scale " << d.scale << " J");
  // Bound: leap-frog's shadow-energy error is O((w dt)^2) ~ (2 * 0.2)^2 / 8 = 2 % at worst per
  // oscillation, and contacts opening/closing add O(dt) errors; 1 % of the energy scale is generous
  // for no drift and tight enough to catch a missing term (a missing term is O(100 %)).
  CHECK(d.max_dev < 0.01 * d.scale);
}

TEST_CASE("energy ledger closes with friction, local damping and gravity", "[validation][energy]") {
  const auto d = run_ledger(0.5, 0.3, -1000.0, 0.2);
  INFO("max |dE| = " << d.max_dev << " J, scale " << d.scale << " J");
  CHECK(d.max_dev < 0.01 * d.scale);
}
