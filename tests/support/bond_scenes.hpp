// Bonded test scenes shared by the bond validation and regression tests (configuration only).
#pragma once
#include <algorithm>
#include <cstdint>
#include <vector>
#include "dem/core/bond_store.hpp"
#include "support/scenes.hpp"

namespace dem::test {

/// Case 9 material (docs/model.md §4.5, §6): R̄ = 1 mm, k̄ = 3.183e12 Pa/m (k̄ A = 1e7 N/m),
/// σ̄_c = τ̄_c = 15.915 MPa (50 N / A).
inline ParallelBondParams case9_bond() {
  ParallelBondParams b;
  b.r_bar = 1e-3;
  b.k_n_bar = b.k_s_bar = 3.183e12;
  b.sigma_c = b.tau_c = 15.915e6;
  return b;
}

// side^3 jittered cubic cluster (radii 0.95-1 r, spacing 2 r) with parallel bonds to all lattice
// neighbours within 0.2 r and contact bonds along x in the bottom layer, between two planes.
struct BondedCluster {
  Simulation sim;
  BondStore bonds;
  BondedCluster(SimParams prm, int side, Real sigma_c, Real v_wall, Real top_gap) : sim(prm), bonds(sim) {
    const Real r = 1.5e-3;
    std::vector<ParticleSpec> v;
    std::uint64_t state = 12345;
    auto rnd = [&]() {  // deterministic LCG in [0, 1)
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      return static_cast<Real>(state >> 11) / static_cast<Real>(1ull << 53);
    };
    for (int z = 0; z < side; ++z)
      for (int y = 0; y < side; ++y)
        for (int x = 0; x < side; ++x) {
          // The bottom layer (contact-bonded along x) has equal radii and no x jitter, so its contact
          // bonds start touching (a contact bond's normal force is absolute, not stress-free).
          const bool bottom = z == 0;
          const Real rr = bottom ? r : r * (0.95 + 0.05 * rnd());
          const Real jx = bottom ? 0 : 0.04 * r * (rnd() - 0.5);
          v.push_back(sphere(2 * r * x + jx, 2 * r * y + 0.04 * r * (rnd() - 0.5),
                             2 * r * z + 0.04 * r * (rnd() - 0.5) + 1.05 * r, rr, 1e7, 1e7, 0.5));
        }
    sim.add_particles(v);
    for (int x = 0; x + 1 < side; ++x)
      for (int y = 0; y < side; ++y) {
        const auto a = static_cast<Index>(y * side + x);
        bonds.add_contact_bond(a, a + 1, ContactBondStrength{5.0, 5.0});
      }
    ParallelBondParams bp = case9_bond();
    bp.sigma_c = bp.tau_c = sigma_c;
    bonds.install_parallel_bonds(0, 0, 0.2 * r, bp);
    Real top = 0;
    for (const auto& s : v) top = std::max(top, s.z + s.radius);
    top += top_gap;
    sim.add_plane({0, 0, 0.0}, {0, 0, 1}, 1e8, 1e8, 0.3, "bottom");
    sim.add_plane({0, 0, top}, {0, 0, -1}, 1e8, 1e8, 0.3, "top");
    sim.set_wall_velocity(1, {0, 0, -v_wall});
  }
};

}  // namespace dem::test
