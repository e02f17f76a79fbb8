// SoA particle storage: validation, padding, permutation, radius change at constant density.
#include "dem/core/particle_store.hpp"
#include <cmath>
#include <numbers>
#include <sstream>

namespace dem::core {

namespace {
constexpr Real kFourThirdsPi = 4.0 / 3.0 * std::numbers::pi;

template <class V> void permute(V& v, std::span<const Index> perm, std::size_t n) {
  V out(v.size());
  for (std::size_t k = 0; k < n; ++k) out[k] = v[perm[k]];
  for (std::size_t k = n; k < v.size(); ++k) out[k] = v[k];
  v.swap(out);
}
}  // namespace

void validate_spec(const ParticleSpec& s, std::size_t i) {
  auto fail = [&](const char* what, Real value, const char* allowed) {
    std::ostringstream os;
    os << "particle " << i << ": " << what << " = " << value << " is invalid (allowed: " << allowed << ")";
    throw InvalidInput(os.str());
  };
  if (!std::isfinite(s.x) || !std::isfinite(s.y) || !std::isfinite(s.z))
    fail("position", std::isfinite(s.x) ? (std::isfinite(s.y) ? s.z : s.y) : s.x, "finite");
  if (!(s.radius > 0) || !std::isfinite(s.radius)) fail("radius", s.radius, "finite, > 0");
  if (!(s.density > 0) || !std::isfinite(s.density)) fail("density", s.density, "finite, > 0 (zero mass)");
  if (!(s.k_n >= 0) || !std::isfinite(s.k_n)) fail("k_n", s.k_n, "finite, >= 0");
  if (!(s.k_s >= 0) || !std::isfinite(s.k_s)) fail("k_s", s.k_s, "finite, >= 0");
  if (!(s.mu >= 0) || !std::isfinite(s.mu)) fail("mu", s.mu, "finite, >= 0");
}

void ParticleStore::resize_padded(std::size_t n) {
  const std::size_t b = kernels::kLanes;  // not the ISA width: checkpoints are the same for every ISA
  const std::size_t padded = (n + b - 1) / b * b;
  // Padding lanes are inert (the fill values of DEM_PARTICLE_REAL_FIELDS).
  for_each_real_field(*this, [&](const char*, auto& v, Real fill) { v.resize(padded, fill); });
  for_each_tag_field(*this, [&](const char*, auto& v) { v.resize(n); });
}

Block ParticleStore::add_block(std::span<const ParticleSpec> specs, bool is_sortable) {
  for (std::size_t k = 0; k < specs.size(); ++k) validate_spec(specs[k], n_ + k);
  const std::size_t begin = n_;
  // Re-pad: shrink the padding of the previous size first (padding lanes hold inert values).
  for_each_real_field(*this, [&](const char*, auto& v, Real) { v.resize(n_); });
  resize_padded(n_ + specs.size());
  for (std::size_t k = 0; k < specs.size(); ++k) {
    const ParticleSpec& s = specs[k];
    const std::size_t i = begin + k;
    x[i] = x0[i] = s.x, y[i] = y0[i] = s.y, z[i] = z0[i] = s.z;
    vx[i] = vy[i] = vz[i] = wx[i] = wy[i] = wz[i] = 0;
    radius[i] = s.radius;
    density[i] = s.density;
    k_n[i] = s.k_n, k_s[i] = s.k_s, mu[i] = s.mu;
    group[i] = s.group, flags[i] = s.flags, material[i] = s.material;
    free_t[i] = (s.flags & kFixedTranslation) ? 0.0 : 1.0;
    free_r[i] = (s.flags & kFixedRotation) ? 0.0 : 1.0;
    id[i] = static_cast<Index>(index_of_id_.size());
    index_of_id_.push_back(static_cast<Index>(i));
    update_mass(i);
  }
  n_ += specs.size();
  Block blk{begin, n_, is_sortable};
  blocks_.push_back(blk);
  return blk;
}

void ParticleStore::update_mass(std::size_t i) {
  const Real r = radius[i];
  mass[i] = density[i] * kFourThirdsPi * r * r * r;
  inv_mass[i] = 1.0 / mass[i];
  inv_inertia[i] = 1.0 / (0.4 * mass[i] * r * r);  // solid sphere, I = 2/5 m r^2
}

void ParticleStore::set_radius_keep_momentum(std::size_t i, Real r_new) {
  if (!(r_new > 0) || !std::isfinite(r_new)) {
    std::ostringstream os;
    os << "particle index " << i << ": new radius " << r_new << " is invalid (allowed: finite, > 0)";
    throw InvalidInput(os.str());
  }
  const Real m_old = mass[i], i_old = 0.4 * m_old * radius[i] * radius[i];
  radius[i] = r_new;
  update_mass(i);
  const Real sv = m_old / mass[i];
  const Real sw = i_old * inv_inertia[i];
  vx[i] *= sv, vy[i] *= sv, vz[i] *= sv;
  wx[i] *= sw, wy[i] *= sw, wz[i] *= sw;
}

void ParticleStore::apply_permutation(std::span<const Index> perm) {
  for_each_real_field(*this, [&](const char*, auto& v, Real) { permute(v, perm, n_); });
  for_each_tag_field(*this, [&](const char*, auto& v) { permute(v, perm, n_); });
  for (std::size_t k = 0; k < n_; ++k) index_of_id_[id[k]] = static_cast<Index>(k);
}

}  // namespace dem::core
