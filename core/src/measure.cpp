// Measurement spheres (docs/model.md §4.10). One serial pass over the particles, the pair list, the
// wall-contact list and the bond list, in store order: deterministic and O(N + contacts).
#include "dem/core/measure.hpp"
#include <algorithm>
#include <cmath>
#include <numbers>
#include <string>
#include <vector>

namespace dem::core {

namespace {
using V3 = std::array<Real, 3>;
constexpr Real kPi = std::numbers::pi_v<Real>;

inline Real ball_volume(Real r) noexcept { return 4.0 / 3.0 * kPi * r * r * r; }

/// Accumulates sum a_i b_j (row-major).
struct Outer {
  std::array<Real, 9> m{};
  void add(const V3& a, const V3& b) noexcept {
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) m[3 * r + c] += a[r] * b[c];
  }
};

std::array<Real, 9> symmetrised(const std::array<Real, 9>& m, Real scale) noexcept {
  std::array<Real, 9> s{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) s[3 * r + c] = 0.5 * scale * (m[3 * r + c] + m[3 * c + r]);
  return s;
}

/// True if the touching pair (lo, hi), lo < hi, is in the pair list with overlap >= 0.
bool pair_touching(const PairList& pl, Index lo, Index hi) noexcept {
  if (pl.row.size() <= static_cast<std::size_t>(lo) + 1) return false;
  const auto first = pl.j.begin() + pl.row[lo], last = pl.j.begin() + pl.row[lo + 1];
  const auto it = std::lower_bound(first, last, hi);
  return it != last && *it == hi && pl.overlap[static_cast<std::size_t>(it - pl.j.begin())] >= 0;
}
}  // namespace

Real sphere_intersection_volume(Real r1, Real r2, Real d) {
  if (!(r1 > 0) || !(r2 > 0)) return 0;
  if (d >= r1 + r2) return 0;
  if (d <= std::fabs(r1 - r2)) return ball_volume(std::min(r1, r2));
  // Lens of two spheres at centre distance d (sum of the two spherical caps).
  const Real h = r1 + r2 - d;
  return kPi * h * h * (d * d + 2 * d * (r1 + r2) - 3 * (r1 - r2) * (r1 - r2)) / (12 * d);
}

std::array<Real, 3> symmetric_eigenvalues(const std::array<Real, 9>& m) {
  Real a[3][3];
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) a[r][c] = 0.5 * (m[3 * r + c] + m[3 * c + r]);
  Real norm2 = 0;
  for (auto& row : a)
    for (Real v : row) norm2 += v * v;
  constexpr int kPairs[3][2] = {{0, 1}, {0, 2}, {1, 2}};
  for (int sweep = 0; sweep < 64; ++sweep) {
    const Real off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    if (!(off > 1e-36 * norm2)) break;  // converged (quadratically) or zero matrix
    for (const auto& pq : kPairs) {
      const int p = pq[0], q = pq[1];
      if (a[p][q] == 0) continue;
      const Real theta = (a[q][q] - a[p][p]) / (2 * a[p][q]);
      const Real t = std::fabs(theta) > 1e150
                         ? 0.5 / theta
                         : std::copysign(Real(1), theta) / (std::fabs(theta) + std::sqrt(theta * theta + 1));
      const Real c = 1 / std::sqrt(t * t + 1), s = t * c;
      for (int k = 0; k < 3; ++k) {  // A J
        const Real akp = a[k][p], akq = a[k][q];
        a[k][p] = c * akp - s * akq, a[k][q] = s * akp + c * akq;
      }
      for (int k = 0; k < 3; ++k) {  // J^T (A J)
        const Real apk = a[p][k], aqk = a[q][k];
        a[p][k] = c * apk - s * aqk, a[q][k] = s * apk + c * aqk;
      }
      a[p][q] = a[q][p] = 0;
    }
  }
  std::array<Real, 3> ev{a[0][0], a[1][1], a[2][2]};
  std::sort(ev.begin(), ev.end(), [](Real x, Real y) { return x > y; });
  return ev;
}

void for_each_contact_force(const Simulation& sim, const BondStore* bonds,
                            const std::function<void(const ContactForceView&)>& fn) {
  const ParticleStore& ps = sim.particles();
  const PairList& pl = sim.pairs();
  for (std::size_t c = 0; c < pl.size(); ++c) {
    const Real u = pl.overlap[c];
    if (!(u >= 0)) continue;
    fn({false, pl.i[c], pl.j[c], V3{pl.n_x[c], pl.n_y[c], pl.n_z[c]}, V3{pl.f_x[c], pl.f_y[c], pl.f_z[c]}, u, true,
        true});
  }
  const WallContactList& wl = sim.wall_contacts();
  for (std::size_t c = 0; c < wl.size(); ++c) {
    const Real u = wl.overlap[c];
    if (!(u >= 0)) continue;
    fn({true, wl.p[c], wl.p[c], V3{wl.n_x[c], wl.n_y[c], wl.n_z[c]}, V3{wl.f_x[c], wl.f_y[c], wl.f_z[c]}, u, true,
        false});
  }
  // A parallel bond acts in parallel with the pair-list contact of the same pair: its force is added,
  // but a touching pair counts once.
  if (!bonds) return;
  for (std::size_t c = 0; c < bonds->size(); ++c) {
    const bool intact = bonds->is_intact[c] != 0;
    const bool contact_kind = bonds->kind[c] == BondKind::contact;
    const Real u = bonds->overlap[c];
    if (!intact && !(contact_kind && u >= 0)) continue;
    const Index a = ps.index_of(bonds->id_a[c]), b = ps.index_of(bonds->id_b[c]);
    const bool counts = contact_kind || !pair_touching(pl, std::min(a, b), std::max(a, b));
    fn({false, a, b, V3{bonds->n_x[c], bonds->n_y[c], bonds->n_z[c]}, V3{bonds->f_x[c], bonds->f_y[c], bonds->f_z[c]},
        u, counts, contact_kind});
  }
}

std::vector<SlabStress> slab_stress(const Simulation& sim, const BondStore* bonds, std::uint8_t group, Real z_bot,
                                    Real z_top, const std::vector<Real>& volumes) {
  const std::size_t n_slabs = volumes.size();
  const Real h = n_slabs ? (z_top - z_bot) / static_cast<Real>(n_slabs) : Real(0);
  if (n_slabs == 0 || !(h > 0) || !std::isfinite(h))
    throw InvalidInput("slab_stress: needs at least one slab and z_top > z_bot (z_bot = " + std::to_string(z_bot) +
                       ", z_top = " + std::to_string(z_top) + ")");
  for (Real v : volumes)
    if (!(v > 0) || !std::isfinite(v))
      throw InvalidInput("slab_stress: every slab volume must be finite and > 0 (got " + std::to_string(v) + ")");
  const ParticleStore& ps = sim.particles();
  const std::size_t n = ps.size();
  constexpr std::size_t kNone = ~std::size_t{0};
  std::vector<std::size_t> slab(n, kNone);
  std::vector<SlabStress> out(n_slabs);
  for (std::size_t k = 0; k < n_slabs; ++k)
    out[k].z_lo = z_bot + h * static_cast<Real>(k), out[k].z_hi = z_bot + h * static_cast<Real>(k + 1);
  for (std::size_t i = 0; i < n; ++i) {
    if (ps.group[i] != group) continue;
    const Real t = (ps.z[i] - z_bot) / h;
    if (!(t >= 0) || !(t < static_cast<Real>(n_slabs))) continue;
    slab[i] = static_cast<std::size_t>(t);
    ++out[slab[i]].n_balls;
  }
  std::vector<Outer> sum(n_slabs);
  for_each_contact_force(sim, bonds, [&](const ContactForceView& k) {
    if (k.wall) {
      if (slab[k.a] == kNone) return;
      const Real l = ps.radius[k.a] - 0.5 * k.u;
      sum[slab[k.a]].add(V3{-l * k.n[0], -l * k.n[1], -l * k.n[2]}, k.f);
      return;
    }
    const Real la = ps.radius[k.a] - 0.5 * k.u, lb = ps.radius[k.b] - 0.5 * k.u;
    if (slab[k.b] != kNone) sum[slab[k.b]].add(V3{-lb * k.n[0], -lb * k.n[1], -lb * k.n[2]}, k.f);
    if (slab[k.a] != kNone)
      sum[slab[k.a]].add(V3{la * k.n[0], la * k.n[1], la * k.n[2]}, V3{-k.f[0], -k.f[1], -k.f[2]});
  });
  for (std::size_t k = 0; k < n_slabs; ++k) {
    out[k].stress = symmetrised(sum[k].m, -1 / volumes[k]);
    out[k].principal = symmetric_eigenvalues(out[k].stress);
  }
  return out;
}

MeasureResult measure(const Simulation& sim, const BondStore* bonds, const MeasureSphere& s,
                      std::uint8_t sample_group) {
  const Real R = s.radius;
  if (!(R > 0) || !std::isfinite(R) || !std::isfinite(s.centre[0]) || !std::isfinite(s.centre[1]) ||
      !std::isfinite(s.centre[2]))
    throw InvalidInput("measure: sphere radius must be finite and > 0, centre finite (radius = " + std::to_string(R) +
                       ")");
  const ParticleStore& ps = sim.particles();
  const std::size_t n = ps.size();
  const Real R2 = R * R;
  const Real cx = s.centre[0], cy = s.centre[1], cz = s.centre[2];
  auto inside_point = [&](Real x, Real y, Real z) {
    const Real dx = x - cx, dy = y - cy, dz = z - cz;
    return dx * dx + dy * dy + dz * dz < R2;
  };

  MeasureResult res;
  // 1. Balls: which sample balls are inside, material volume (exact lenses at the boundary), ΣV_p.
  std::vector<std::uint8_t> inside(n, 0);
  std::vector<int> n_all(n, 0), n_mech(n, 0);  // contact counts of inside balls
  Real v_mat = 0, sum_vp = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (ps.group[i] != sample_group) continue;
    const Real dx = ps.x[i] - cx, dy = ps.y[i] - cy, dz = ps.z[i] - cz;
    const Real d2 = dx * dx + dy * dy + dz * dz;
    const Real r = ps.radius[i];
    if (d2 >= (R + r) * (R + r)) continue;
    v_mat += sphere_intersection_volume(R, r, std::sqrt(d2));
    if (d2 < R2) {
      inside[i] = 1;
      ++res.n_balls;
      sum_vp += ball_volume(r);
    }
  }

  Outer pfc, love;  // pfc: sum (x_c - x_p) (x) F^{c->p}; love: sum f (x) l
  std::size_t n_love = 0;
  // A ball-ball contact (pair or bond): normal nv from a to b, overlap u, force f on b.
  auto ball_ball = [&](Index a, Index b, const V3& nv, Real u, const V3& f, bool counts, bool lens) {
    const bool sa = ps.group[a] == sample_group, sb = ps.group[b] == sample_group;
    if (!sa && !sb) return;
    const Real la = ps.radius[a] - 0.5 * u, lb = ps.radius[b] - 0.5 * u;
    if (inside[b]) pfc.add(V3{-lb * nv[0], -lb * nv[1], -lb * nv[2]}, f);
    if (inside[a]) pfc.add(V3{la * nv[0], la * nv[1], la * nv[2]}, V3{-f[0], -f[1], -f[2]});
    const bool c_in = inside_point(ps.x[a] + la * nv[0], ps.y[a] + la * nv[1], ps.z[a] + la * nv[2]);
    if (c_in) love.add(f, V3{(la + lb) * nv[0], (la + lb) * nv[1], (la + lb) * nv[2]});
    if (counts) {
      if (inside[a]) ++n_all[a], n_mech[a] += sb;
      if (inside[b]) ++n_all[b], n_mech[b] += sa;
      n_love += c_in;
    }
    if (lens && c_in && sa && sb && u > 0)
      v_mat -= sphere_intersection_volume(ps.radius[a], ps.radius[b], ps.radius[a] + ps.radius[b] - u);
  };

  // 2. Every contact: ball-ball (pairs and bonds) and ball-wall (x_c = x_p - l n).
  for_each_contact_force(sim, bonds, [&](const ContactForceView& k) {
    if (!k.wall) return ball_ball(k.a, k.b, k.n, k.u, k.f, k.counts, k.lens);
    const Index p = k.a;
    if (ps.group[p] != sample_group) return;
    const Real l = ps.radius[p] - 0.5 * k.u;
    const V3 arm{-l * k.n[0], -l * k.n[1], -l * k.n[2]};  // x_c - x_p
    if (inside[p]) pfc.add(arm, k.f), ++n_all[p], ++n_mech[p];
    // Body 1 = wall (at x_c), body 2 = ball: branch vector x_p - x_c.
    if (inside_point(ps.x[p] + arm[0], ps.y[p] + arm[1], ps.z[p] + arm[2]))
      love.add(k.f, V3{-arm[0], -arm[1], -arm[2]}), ++n_love;
  });

  // 5. Results.
  const Real v_sphere = ball_volume(R);
  res.porosity = 1 - v_mat / v_sphere;
  res.stress_pfc = symmetrised(pfc.m, sum_vp > 0 ? -(1 - res.porosity) / sum_vp : Real(0));
  res.stress_love = symmetrised(love.m, 1 / v_sphere);
  res.principal = symmetric_eigenvalues(res.stress_pfc);
  res.n_contacts = n_love;
  std::size_t sum_all = 0, sum_mech = 0, n_mech_balls = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!inside[i]) continue;
    sum_all += static_cast<std::size_t>(n_all[i]);
    if (n_mech[i] >= 2) sum_mech += static_cast<std::size_t>(n_mech[i]), ++n_mech_balls;
  }
  res.coordination = res.n_balls ? static_cast<Real>(sum_all) / static_cast<Real>(res.n_balls) : Real(0);
  res.coordination_mechanical = n_mech_balls ? static_cast<Real>(sum_mech) / static_cast<Real>(n_mech_balls) : Real(0);
  return res;
}

}  // namespace dem::core
