// Bitwise thread invariance: a 2,000-particle frictional run gives identical state at 1, 2, 4 threads
// (the linear law, and Hertz-Mindlin with rolling resistance).
#include <catch2/catch.hpp>
#include <tbb/global_control.h>
#include "support/scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {
std::vector<Real> run_with_threads(std::size_t threads, bool hertz_rolling = false) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  SimParams p;
  if (hertz_rolling) {  // Hertz-Mindlin (soft: E = 1 GPa, for this timestep) with Tsuji damping and rolling
    p.contact_law = ContactLawKind::hertz_mindlin;
    p.hertz_mindlin = {1e9, 0.3, 0.5};
    p.has_viscous = true;
    p.rolling = {0.1, 0.3};
  }
  p.dt = 1e-6;
  p.gravity = {0, 0, -1000};
  p.skin = 2e-4;
  p.track_energy = true;
  p.grain_pairs = 512;  // small blocks so that 2 and 4 threads really split the work
  p.grain_particles = 128;
  p.check_timestep = false;
  Simulation sim(p);
  add_random_packing(sim, 2000, 0.002, 0.003, 5);
  sim.run(3000);
  sim.set_wall_velocity(0, {0.02, 0, 0});  // shear the floor: slip, rotation, history
  sim.run(1000);
  const auto& ps = sim.particles();
  std::vector<Real> out;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    out.push_back(static_cast<Real>(ps.id[i]));
    for (Real v : {ps.x[i], ps.y[i], ps.z[i], ps.vx[i], ps.wy[i], ps.fx[i], ps.tz[i], ps.rot_x[i]}) out.push_back(v);
  }
  const auto& pl = sim.pairs();
  for (const auto* v : {&pl.mr_x, &pl.mr_z, &sim.wall_contacts().mr_y}) out.insert(out.end(), v->begin(), v->end());
  out.push_back(sim.energy().total());
  out.push_back(sim.wall_props(0).force[0]);
  return out;
}
}  // namespace

TEST_CASE("thread invariance: 1, 2 and 4 threads give bitwise identical results", "[regression][threads]") {
  const auto r1 = run_with_threads(1);
  const auto r2 = run_with_threads(2);
  const auto r4 = run_with_threads(4);
  CHECK(r1 == r2);  // operator== on doubles: bitwise equality (no NaNs in a healthy run)
  CHECK(r1 == r4);
}

TEST_CASE("thread invariance with Hertz-Mindlin and rolling resistance: 1, 2 and 4 threads",
          "[regression][threads][hertz]") {
  const auto r1 = run_with_threads(1, true);
  const auto r2 = run_with_threads(2, true);
  const auto r4 = run_with_threads(4, true);
  CHECK(r1 == r2);
  CHECK(r1 == r4);
  CHECK(r1 != run_with_threads(1));  // the law is really another one
}
