// Membrane test scenes: platens plus a membrane, optionally around a rigid core cylinder.
#pragma once
#include <memory>
#include "dem/membrane/membrane.hpp"
#include "support/scenes.hpp"

namespace dem::test {

struct MembraneScene {
  std::unique_ptr<Simulation> sim;
  std::unique_ptr<core::BondStore> bonds;
  std::unique_ptr<membrane::Membrane> mem;
  std::size_t core_wall = 0;
};

/// Reference geometry (R0 = 25 mm, H = 100 mm, d_min = 2 mm). The platen discs are slightly smaller
/// than R0 so that the membrane never touches their rims in these tests.
inline MembraneScene make_membrane_scene(const membrane::MembraneParams& mp, bool rigid_core, Real dt = 1e-7,
                                         Real r0 = 0.025, Real h = 0.1) {
  MembraneScene s;
  SimParams p;
  p.dt = dt;
  p.skin = 2e-4;
  p.check_timestep = false;
  s.sim = std::make_unique<Simulation>(p);
  const std::size_t bot = s.sim->add_disc({0, 0, 0}, {0, 0, 1}, r0 - 0.002, 1e8, 1e8, 0.0, "bottom platen");
  const std::size_t top = s.sim->add_disc({0, 0, h}, {0, 0, -1}, r0 - 0.002, 1e8, 1e8, 0.0, "top platen");
  // The core covers the platens' span plus 5 % of H each side, short of the clamped end rings.
  if (rigid_core)
    s.core_wall = s.sim->add_cylinder_outer({0, 0, -0.05 * h}, {0, 0, 1}, r0, 1.1 * h, 1e8, 1e8, 0.0, "core");
  s.bonds = std::make_unique<core::BondStore>(*s.sim);
  membrane::MembraneGeometry g;
  g.r_sample = r0;
  g.d_min = 0.002;
  g.bottom_wall = bot;
  g.top_wall = top;
  s.mem = std::make_unique<membrane::Membrane>(*s.sim, *s.bonds, g, mp);
  return s;
}

}  // namespace dem::test
