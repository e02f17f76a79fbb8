// Ready-made particle arrangements (lattices with seeded polydisperse radii).
#include "dem/core/scenes.hpp"
#include <cmath>
#include "dem/core/rng.hpp"

namespace dem::core {

std::vector<ParticleSpec> lattice_spheres(std::size_t n, Real d_min, Real d_max, std::array<Real, 3> lo,
                                          std::array<Real, 3> hi, Real gap, std::uint64_t seed,
                                          const ParticleSpec& material) {
  if (!(d_min > 0) || !(d_max >= d_min)) throw InvalidInput("lattice_spheres: need 0 < d_min <= d_max");
  const Real a = d_max * gap;
  std::vector<ParticleSpec> out;
  for (Real z = lo[2] + 0.5 * a; z <= hi[2] - 0.5 * a && out.size() < n; z += a)
    for (Real y = lo[1] + 0.5 * a; y <= hi[1] - 0.5 * a && out.size() < n; y += a)
      for (Real x = lo[0] + 0.5 * a; x <= hi[0] - 0.5 * a && out.size() < n; x += a) {
        ParticleSpec s = material;
        const std::uint64_t k = out.size();
        const Real d = d_min + (d_max - d_min) * uniform01(seed, 1, k);
        // Small jitter breaks the lattice symmetry so packings are generic.
        s.x = x + 0.05 * a * (uniform01(seed, 2, k) - 0.5);
        s.y = y + 0.05 * a * (uniform01(seed, 3, k) - 0.5);
        s.z = z;
        s.radius = 0.5 * d;
        out.push_back(s);
      }
  return out;
}

std::vector<ParticleSpec> lattice_spheres_in_cylinder(std::size_t n, Real d_min, Real d_max, Real r_cyl,
                                                      Real z_lo, Real z_hi, Real gap, std::uint64_t seed,
                                                      const ParticleSpec& material) {
  const Real a = d_max * gap;
  const Real r_in = r_cyl - 0.5 * d_max - 0.05 * a;
  std::vector<ParticleSpec> out;
  std::vector<ParticleSpec> box = lattice_spheres(static_cast<std::size_t>(-1) / 2, d_min, d_max,
                                                  {-r_cyl, -r_cyl, z_lo}, {r_cyl, r_cyl, z_hi}, gap, seed, material);
  for (const auto& s : box) {
    if (out.size() >= n) break;
    if (std::hypot(s.x, s.y) <= r_in) out.push_back(s);
  }
  return out;
}

void grow_radii(Simulation& sim, Real factor) {
  if (!(factor > 0) || !std::isfinite(factor)) throw InvalidInput("grow_radii: factor must be finite, > 0");
  ParticleStore& ps = sim.particles();
  for (const Block& b : ps.blocks()) {
    if (!b.is_sortable) continue;
    for (std::size_t i = b.begin; i < b.end; ++i)
      if (ps.free_t[i] > 0) ps.set_radius_keep_momentum(i, ps.radius[i] * factor);
  }
  sim.request_rebuild();
}

}  // namespace dem::core
