// API misuse fails with a clear exception, never undefined behaviour.
#include <catch2/catch.hpp>
#include <limits>
#include "support/scenes.hpp"

using namespace dem;
using namespace dem::test;

TEST_CASE("bad particle specs are rejected with the quantity named", "[unit][api]") {
  Simulation sim(exact_params(1e-7));
  auto bad = [&](ParticleSpec s) {
    std::vector<ParticleSpec> v{s};
    sim.add_particles(v);
  };
  CHECK_THROWS_WITH(bad(sphere(0, 0, 0, -0.001)), Catch::Contains("radius"));
  CHECK_THROWS_WITH(bad(sphere(0, 0, 0, 0.0)), Catch::Contains("radius"));
  CHECK_THROWS_WITH(bad(sphere(0, 0, 0, 0.001, 1e7, 1e7, 0.5, 0.0)), Catch::Contains("zero mass"));
  CHECK_THROWS_WITH(bad(sphere(std::numeric_limits<Real>::quiet_NaN(), 0, 0, 0.001)), Catch::Contains("position"));
  CHECK_THROWS_WITH(bad(sphere(0, 0, 0, 0.001, -1.0)), Catch::Contains("k_n"));
  CHECK_THROWS_WITH(bad(sphere(0, 0, 0, 0.001, 1e7, 1e7, -0.1)), Catch::Contains("mu"));
  CHECK(sim.particles().size() == 0);  // nothing half-added
}

TEST_CASE("bad parameters and walls are rejected", "[unit][api]") {
  SimParams p = exact_params(1e-7);
  p.dt = -1;
  CHECK_THROWS_AS(Simulation(p), core::InvalidInput);
  p.dt = std::numeric_limits<Real>::infinity();
  CHECK_THROWS_WITH(Simulation(p), Catch::Contains("dt"));
  p = exact_params(1e-7);
  p.local_damping = 1.0;
  CHECK_THROWS_WITH(Simulation(p), Catch::Contains("local_damping"));
  Simulation sim(exact_params(1e-7));
  CHECK_THROWS_WITH(sim.add_plane({0, 0, 0}, {0, 0, 0}, 1, 1, 0), Catch::Contains("direction"));
  CHECK_THROWS_WITH(sim.add_disc({0, 0, 0}, {0, 0, 1}, -1, 1, 1, 0), Catch::Contains("radius"));
  CHECK_THROWS_WITH(sim.set_timestep(0.0), Catch::Contains("dt"));
}

TEST_CASE("a timestep above the stability limit stops the run with a diagnosis", "[unit][api]") {
  SimParams p = exact_params(1e-7);
  p.check_timestep = true;
  p.timestep_check_interval = 1;
  Simulation sim(p);
  std::vector<ParticleSpec> v{sphere(0, 0, 0, 0.0015), sphere(0.0029, 0, 0, 0.0015)};
  sim.add_particles(v);
  sim.step();  // 1e-7 s is well below sqrt(m/k) ~ 1.4e-6 s
  sim.set_timestep(1e-5);
  CHECK_THROWS_WITH(sim.step(), Catch::Contains("exceeds the critical estimate"));
}

TEST_CASE("health check names step, particle and quantity", "[unit][api]") {
  Simulation sim(exact_params(1e-7));
  std::vector<ParticleSpec> v{sphere(0, 0, 0, 0.0015), sphere(0.0029, 0, 0, 0.0015)};
  sim.add_particles(v);
  sim.step();
  Simulation::HealthLimits lim;
  CHECK_NOTHROW(sim.check_health(lim));  // overlap 1e-4 m / 1.5e-3 m = 0.067 < 0.5
  lim.max_overlap_ratio = 0.05;
  CHECK_THROWS_WITH(sim.check_health(lim),
                    Catch::Contains("overlap") && Catch::Contains("step 1") && Catch::Contains("particle id"));
  lim = Simulation::HealthLimits{};
  auto& ps = sim.particles();
  // The speed limit is a resolution limit (0.1 of the radius per step): with dt = 1e-7 s and r = 1.5 mm,
  // 50 m/s moves 5e-6 m a step (fast, resolved), 2000 m/s 2e-4 m (13 % of r: a blow-up).
  ps.vx[1] = 50;
  CHECK_NOTHROW(sim.check_health(lim));
  ps.vx[1] = 2000;
  CHECK_THROWS_WITH(sim.check_health(lim),
                    Catch::Contains("speed") && Catch::Contains("kinetic blow-up") && Catch::Contains("particle id"));
  ps.vx[1] = 0;
  ps.vy[0] = std::numeric_limits<Real>::quiet_NaN();
  CHECK_THROWS_WITH(sim.check_health(lim), Catch::Contains("velocity"));
  ps.vy[0] = 0;
  lim.hi = {0.001, 1, 1};
  CHECK_THROWS_WITH(sim.check_health(lim), Catch::Contains("left the domain"));
}

TEST_CASE("a particle flown off to an absurd distance stops the run with a diagnosis, not a crash", "[unit][api]") {
  // issue 16 case 7: after a blow-up the cell grid's size overflowed (std::length_error)
  Simulation sim(exact_params(1e-7));
  std::vector<ParticleSpec> v{sphere(0, 0, 0, 0.0015), sphere(0.0029, 0, 0, 0.0015), sphere(1e15, 0, 0, 0.0015)};
  sim.add_particles(v);
  CHECK_THROWS_AS(sim.step(), core::NumericalError);
  CHECK_THROWS_WITH(sim.step(),
                    Catch::Contains("left the scene") && Catch::Contains("particle id 2") && Catch::Contains("step 0"));
}
