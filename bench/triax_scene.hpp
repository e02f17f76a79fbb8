// The reference triaxial benchmark scene (docs/model.md §5.1), shared by bm_membrane and roofline:
// 7,250 sample spheres (d in [2, 4] mm, R0 = 25 mm) inside the 105 x 121 bonded membrane,
// parallel-bonded, at 1 MPa, 2,000 steps after assembly. Header-only, so that bench/callgrind_ab.sh
// can compile bm_membrane.cpp on its own against the membrane and core libraries.
#pragma once
#include <chrono>
#include <cstdio>
#include <memory>
#include "dem/core/bond_store.hpp"
#include "dem/core/scenes.hpp"
#include "dem/membrane/membrane.hpp"

namespace dem::bench {

struct TriaxScene {
  std::unique_ptr<core::Simulation> sim;
  std::unique_ptr<core::BondStore> bonds;  // the sample's parallel bonds (the membrane's are in its RingBonds)
  std::unique_ptr<membrane::Membrane> mem;
  std::size_t n_parallel = 0;
};

/// The scene with membrane parameters mp (legacy_defaults() for the numbers comparable across the
/// project's history, MembraneParams{} for the product's membrane).
inline TriaxScene build_triax_scene(const membrane::MembraneParams& mp) {
  TriaxScene t;
  const auto t0 = std::chrono::steady_clock::now();
  core::SimParams p;
  p.skin = 2e-4;
  p.check_timestep = false;
  t.sim = std::make_unique<core::Simulation>(p);
  core::CylinderSampleSpec spec;
  spec.n_particles = 7250;
  spec.radius = 0.025;
  spec.max_consolidation_steps = 20000;  // the timing needs a dense sample, not a perfect one
  const auto smp = core::prepare_cylinder_sample(*t.sim, spec);
  t.bonds = std::make_unique<core::BondStore>(*t.sim);
  core::ParallelBondParams pb;
  pb.r_bar = 1e-3;
  pb.k_n_bar = pb.k_s_bar = 1e7 / (3.141592653589793 * 1e-6);
  pb.sigma_c = pb.tau_c = 15.915e6;
  t.n_parallel = t.bonds->install_parallel_bonds(0, 0, 1e-6, pb);
  membrane::MembraneGeometry g;
  g.r_sample = 0.025;
  g.d_min = 0.002;
  g.bottom_wall = smp.bottom;
  g.top_wall = smp.top;
  t.mem = std::make_unique<membrane::Membrane>(*t.sim, *t.bonds, g, mp);
  t.sim->remove_wall(smp.cylinder);
  t.sim->step();
  core::SimParams q = t.sim->params();
  q.dt = 0.8 * t.sim->critical_timestep();
  t.sim->set_params(q);
  t.mem->set_pressure(1e6);
  t.sim->run(2000);
  std::fprintf(
      stderr,
      "triax scene: %zu particles (%zu membrane), %zu bonds (%zu parallel, %zu membrane ring), built in %.1f s\n",
      t.sim->particles().size(), t.mem->n_balls(), t.bonds->size() + t.mem->ring_bonds().size(), t.bonds->size(),
      t.mem->ring_bonds().size(), std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return t;
}

}  // namespace dem::bench
