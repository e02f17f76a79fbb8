// Regular packings of fixed balls (simple cubic, FCC) for measurement-sphere and servo tests.
#pragma once
#include <cmath>
#include <vector>
#include "support/scenes.hpp"

namespace dem::test {

enum class Lattice { simple_cubic, fcc };

/// Fixed (translation and rotation) balls of radius r on a lattice with nearest-neighbour distance
/// `nn` (touching: nn = 2r; overlapping: nn < 2r), covering the cube [-half, half]^3 about the origin
/// (a lattice site at the origin). kn = ks = k, mu = 0.5.
inline std::vector<ParticleSpec> lattice_balls(Lattice kind, Real r, Real nn, Real half, Real k = 1e7,
                                               std::uint8_t group = 0) {
  std::vector<ParticleSpec> v;
  auto add = [&](Real x, Real y, Real z) {
    if (std::fabs(x) > half || std::fabs(y) > half || std::fabs(z) > half) return;
    auto s = sphere(x, y, z, r, k, k, 0.5);
    s.flags = kFixedTranslation | kFixedRotation;
    s.group = group;
    v.push_back(s);
  };
  if (kind == Lattice::simple_cubic) {
    const int m = static_cast<int>(std::floor(half / nn));
    for (int i = -m; i <= m; ++i)
      for (int j = -m; j <= m; ++j)
        for (int l = -m; l <= m; ++l) add(i * nn, j * nn, l * nn);
  } else {
    const Real a = nn * std::sqrt(Real(2));  // conventional cubic cell
    const int m = static_cast<int>(std::floor(half / a)) + 1;
    const Real basis[4][3] = {{0, 0, 0}, {0.5, 0.5, 0}, {0.5, 0, 0.5}, {0, 0.5, 0.5}};
    for (int i = -m; i <= m; ++i)
      for (int j = -m; j <= m; ++j)
        for (int l = -m; l <= m; ++l)
          for (const auto& b : basis) add((i + b[0]) * a, (j + b[1]) * a, (l + b[2]) * a);
  }
  return v;
}

/// A simulation holding a fixed lattice, stepped once so that the pair forces exist.
inline Simulation lattice_simulation(Lattice kind, Real r, Real nn, Real half, Real k = 1e7) {
  SimParams p = exact_params(1e-8);
  p.skin = 0.05 * r;
  Simulation sim(p);
  const auto balls = lattice_balls(kind, r, nn, half, k);
  sim.add_particles(balls);
  sim.step();
  return sim;
}

}  // namespace dem::test
