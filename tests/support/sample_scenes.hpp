// A small sample inside the membrane (radius-expansion sample, cylinder removed), for membrane and
// monitor tests.
#pragma once
#include <memory>
#include <tuple>
#include <utility>
#include <vector>
#include "dem/core/scenes.hpp"
#include "support/membrane_scenes.hpp"

namespace dem::test {

struct SampleInMembrane : MembraneScene {
  core::CylinderSample sample;
};

/// A prepared sample (n spheres, d in [2, 4] mm, R0 = r0, consolidated to 50 kPa in the rigid
/// cylinder), made once per (n, r0, seed) and copied for each use.
struct PreparedSample {
  Simulation sim;
  core::CylinderSample sample;
};
inline const PreparedSample& prepared_sample(std::size_t n, Real r0, std::uint64_t seed) {
  static std::vector<std::pair<std::tuple<std::size_t, Real, std::uint64_t>, std::unique_ptr<PreparedSample>>> cache;
  for (const auto& [key, val] : cache)
    if (key == std::make_tuple(n, r0, seed)) return *val;
  SimParams p;
  p.skin = 2e-4;
  p.check_timestep = false;
  auto ps = std::unique_ptr<PreparedSample>(new PreparedSample{Simulation(p), {}});
  core::CylinderSampleSpec spec;
  spec.n_particles = n;
  spec.radius = r0;
  spec.seed = seed;
  spec.max_consolidation_steps = 40000;  // enough for these tests; the packing creeps on slowly after
  ps->sample = core::prepare_cylinder_sample(ps->sim, spec);
  cache.emplace_back(std::make_tuple(n, r0, seed), std::move(ps));
  return *cache.back().second;
}

/// The prepared sample wrapped in a membrane, rigid cylinder removed, dt = 0.8 x critical.
inline SampleInMembrane make_sample_in_membrane(std::size_t n, Real r0, const membrane::MembraneParams& mp,
                                                std::uint64_t seed = 3) {
  SampleInMembrane s;
  const PreparedSample& prep = prepared_sample(n, r0, seed);
  s.sim = std::make_unique<Simulation>(prep.sim);
  s.sample = prep.sample;
  s.bonds = std::make_unique<core::BondStore>(*s.sim);
  membrane::MembraneGeometry g;
  g.r_sample = r0;
  g.d_min = 0.002;
  g.bottom_wall = s.sample.bottom;
  g.top_wall = s.sample.top;
  s.mem = std::make_unique<membrane::Membrane>(*s.sim, *s.bonds, g, mp);
  s.sim->remove_wall(s.sample.cylinder);
  s.sim->step();
  SimParams q = s.sim->params();
  q.dt = 0.8 * s.sim->critical_timestep();
  s.sim->set_params(q);
  return s;
}

}  // namespace dem::test
