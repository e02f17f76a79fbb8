// Ready-made scenes shared by the demo, tests and benchmarks (configuration only, no physics).
#pragma once
#include <cstdint>
#include "dem/core/simulation.hpp"

namespace dem::core {

/// Spheres with diameters uniform in [d_min, d_max] on a loose cubic lattice (spacing d_max * gap)
/// inside the box [lo, hi]; at most n spheres. Seeded, thread-independent.
std::vector<ParticleSpec> lattice_spheres(std::size_t n, Real d_min, Real d_max, std::array<Real, 3> lo,
                                          std::array<Real, 3> hi, Real gap, std::uint64_t seed,
                                          const ParticleSpec& material);

/// Same, restricted to a cylinder of radius r_cyl about the z axis (centres at r <= r_cyl - d_max/2).
std::vector<ParticleSpec> lattice_spheres_in_cylinder(std::size_t n, Real d_min, Real d_max, Real r_cyl,
                                                      Real z_lo, Real z_hi, Real gap, std::uint64_t seed,
                                                      const ParticleSpec& material);

/// Multiplies the radius of every free sample particle of sortable blocks by `factor` (radius
/// expansion), at constant density and momentum, and requests a neighbour rebuild.
void grow_radii(Simulation& sim, Real factor);

}  // namespace dem::core
