// Profiles, shear-band detector and bulge profile of a triaxial sample (see analysis.hpp).
#include "analysis.hpp"
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <numbers>
#include "dem/kernels/detmath.hpp"

namespace dem::scenarios {

namespace {
/// Volume of a sphere (centre zc, radius r) between the planes z = a and z = b (a < b).
double sphere_slab_volume(double zc, double r, double a, double b) {
  const double u1 = std::max(a - zc, -r), u2 = std::min(b - zc, r);
  if (!(u2 > u1)) return 0;
  auto f = [r](double u) { return std::numbers::pi * (r * r * u - u * u * u / 3); };
  return f(u2) - f(u1);
}
}  // namespace

std::vector<SliceStats> sample_profile(const core::Simulation& sim, const core::BondStore* bonds, std::uint8_t group,
                                       double z_bot, double z_top, double area, std::size_t n_slices) {
  std::vector<SliceStats> out(n_slices);
  const double h = z_top - z_bot;
  if (!(h > 0) || n_slices == 0 || !(area > 0)) return out;
  const double dz = h / static_cast<double>(n_slices);
  for (std::size_t k = 0; k < n_slices; ++k)
    out[k].z_lo = z_bot + dz * static_cast<double>(k), out[k].z_hi = out[k].z_lo + dz;
  const auto& ps = sim.particles();
  auto slice_of = [&](double z) -> std::ptrdiff_t {
    if (z < z_bot || z >= z_top) return -1;
    return std::min<std::ptrdiff_t>(static_cast<std::ptrdiff_t>((z - z_bot) / dz),
                                    static_cast<std::ptrdiff_t>(n_slices) - 1);
  };
  std::vector<double> vol(n_slices, 0.0), contacts(n_slices, 0.0), bonded(n_slices, 0.0);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    if (ps.group[i] != group) continue;
    const double r = ps.radius[i];
    for (std::size_t k = 0; k < n_slices; ++k) vol[k] += sphere_slab_volume(ps.z[i], r, out[k].z_lo, out[k].z_hi);
    const auto k = slice_of(ps.z[i]);
    if (k >= 0) ++out[static_cast<std::size_t>(k)].n_spheres;
  }
  const auto& pl = sim.pairs();
  for (std::size_t c = 0; c < pl.size(); ++c) {
    if (pl.overlap[c] < 0) continue;
    const Index i = pl.i[c], j = pl.j[c];
    if (ps.group[i] != group || ps.group[j] != group) continue;
    for (const Index q : {i, j}) {
      const auto k = slice_of(ps.z[q]);
      if (k >= 0) contacts[static_cast<std::size_t>(k)] += 1;
    }
  }
  if (bonds)
    for (std::size_t b = 0; b < bonds->size(); ++b) {
      if (!bonds->is_intact[b] || bonds->kind[b] != core::BondKind::parallel) continue;
      for (const Index id : {bonds->id_a[b], bonds->id_b[b]}) {
        const Index q = ps.index_of(id);
        if (ps.group[q] != group) continue;
        const auto k = slice_of(ps.z[q]);
        if (k >= 0) bonded[static_cast<std::size_t>(k)] += 1;
      }
    }
  for (std::size_t k = 0; k < n_slices; ++k) {
    out[k].solid_fraction = vol[k] / (area * dz);
    const double n = static_cast<double>(out[k].n_spheres);
    out[k].coordination = n > 0 ? contacts[k] / n : 0;
    out[k].bonds_per_sphere = n > 0 ? bonded[k] / n : 0;
  }
  return out;
}

ProfileSpread profile_spread(const std::vector<SliceStats>& p) {
  ProfileSpread s;
  if (p.size() < 5) return s;
  double sf = 0, bd = 0, cn = 0, m = 0;
  for (std::size_t k = 2; k + 2 < p.size(); ++k)
    sf += p[k].solid_fraction, bd += p[k].bonds_per_sphere, cn += p[k].coordination, ++m;
  s.interior_solid_fraction = sf / m, s.interior_bonds_per_sphere = bd / m, s.interior_coordination = cn / m;
  for (const auto& q : p) {
    s.max_solid_fraction_dev =
        std::max(s.max_solid_fraction_dev, std::fabs(q.solid_fraction - s.interior_solid_fraction));
    if (s.interior_bonds_per_sphere > 0)
      s.max_bonds_rel_dev =
          std::max(s.max_bonds_rel_dev, std::fabs(q.bonds_per_sphere / s.interior_bonds_per_sphere - 1));
    if (s.interior_coordination > 0)
      s.max_coordination_rel_dev =
          std::max(s.max_coordination_rel_dev, std::fabs(q.coordination / s.interior_coordination - 1));
  }
  return s;
}

BandResult detect_band(const core::Simulation& sim, std::uint8_t group, const std::vector<double>& w, double z_bot,
                       double z_top, double thickness, double exclude, double r_max, BandOptions opt) {
  BandResult best;
  const auto& ps = sim.particles();
  const double h = z_top - z_bot, zc = 0.5 * (z_bot + z_top);
  std::vector<std::size_t> idx;
  double w_sum = 0;
  // The interior only: the spheres of the layers against the platens and the membrane roll on those
  // frictionless boundaries and would otherwise be found as the "band" (measured: a horizontal slab at a
  // platen, a vertical shell at the membrane).
  for (std::size_t i = 0; i < ps.size() && i < w.size(); ++i) {
    if (ps.group[i] != group || ps.z[i] < z_bot + exclude || ps.z[i] > z_top - exclude) continue;
    if (ps.x[i] * ps.x[i] + ps.y[i] * ps.y[i] > r_max * r_max) continue;
    idx.push_back(i), w_sum += w[i];
  }
  const std::size_t n = idx.size();
  if (n < 20 || !(w_sum > 0) || !(h > 0) || !(thickness > 0)) return best;
  // the weights: w, or 1 for the top_share highest w and 0 for the rest (ties at the cut count in)
  std::vector<double> wt(n);
  for (std::size_t q = 0; q < n; ++q) wt[q] = w[idx[q]];
  if (opt.top_share > 0) {
    const auto n_top = std::clamp<std::size_t>(static_cast<std::size_t>(opt.top_share * static_cast<double>(n)), 1, n);
    std::vector<double> v = wt;
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(n_top - 1), v.end(), std::greater<>());
    const double cut = v[n_top - 1];
    for (auto& x : wt) x = x >= cut ? 1.0 : 0.0;
  }
  const double wt_sum = std::accumulate(wt.begin(), wt.end(), 0.0);
  const double w_mean = wt_sum / static_cast<double>(n);
  double wt_var = 0;  // the weights' variance over the interior (the matched filter's noise)
  for (const double x : wt) wt_var += (x - w_mean) * (x - w_mean);
  wt_var /= static_cast<double>(n);
  const bool by_significance = opt.score == BandScore::significance;
  if (by_significance && !(wt_var > 0)) return best;  // a uniform field: no slab stands out
  std::vector<double> widths;
  for (const double f : opt.thickness_factors) widths.push_back(f * thickness);
  if (widths.empty()) widths.push_back(thickness);
  double bn[3] = {0, 0, 1}, s_lo = 0, s_hi = 0;                     // the best slab: normal and projection range
  const std::size_t min_count = std::max<std::size_t>(10, n / 20);  // a band holds at least 5 % of the spheres
  double best_score = -std::numeric_limits<double>::infinity();
  std::vector<std::pair<double, double>> sw(n);  // (projection, weight)
  // one direction: the normal `dip` deg from the vertical (the plane's dip), towards azimuth `az`
  const auto try_direction = [&](int dip, int az) {
    Real sd = 0, cd = 0, sa = 0, ca = 0;
    det::sincos(dip * std::numbers::pi / 180, sd, cd);
    det::sincos(az * std::numbers::pi / 180, sa, ca);
    const double nx = sd * ca, ny = sd * sa, nz = cd;
    for (std::size_t q = 0; q < n; ++q) {
      const std::size_t i = idx[q];
      sw[q] = {nx * ps.x[i] + ny * ps.y[i] + nz * (ps.z[i] - zc), wt[q]};
    }
    std::sort(sw.begin(), sw.end());
    for (const double t : widths) {
      // slide a window of thickness t over the sorted projections
      std::size_t lo = 0;
      double acc = 0;
      for (std::size_t hi = 0; hi < n; ++hi) {
        acc += sw[hi].second;
        while (sw[hi].first - sw[lo].first > t) acc -= sw[lo].second, ++lo;
        // whole windows only: [sw[hi] - t, sw[hi]] inside the data (a part-window at the low end
        // would be a thinner slab, which with rank weights can reach the ceiling contrast on few spheres)
        const std::size_t cnt = hi - lo + 1;
        if (cnt < min_count || sw[hi].first - sw.front().first < t) continue;
        const double c = static_cast<double>(cnt);
        const double contrast = (acc / c) / w_mean;
        const double significance = wt_var > 0 ? (acc - c * w_mean) / std::sqrt(c * wt_var) : 0;
        const double score = by_significance ? significance : contrast;
        if (!(score > best_score)) continue;
        const double z_axis = (zc + (sw[hi].first - 0.5 * t) / cd - z_bot) / h;  // cd > 0: dip <= 85
        if (opt.through_axis && !(z_axis >= 0.1 && z_axis <= 0.9)) continue;
        best_score = score;
        best.found = true;
        best.contrast = contrast;
        best.significance = significance;
        best.dip_deg = dip, best.dip_direction_deg = az;
        best.share = acc / wt_sum;
        best.fraction_inside = c / static_cast<double>(n);
        best.thickness = t;
        s_lo = sw[hi].first - t, s_hi = sw[hi].first;
        bn[0] = nx, bn[1] = ny, bn[2] = nz;
        best.z_axis = z_axis;
      }
    }
  };
  for (int dip = 0; dip <= 85; dip += 5)
    for (int az = 0; az < 360; az += dip == 0 ? 360 : 5) try_direction(dip, az);
  if (best.found && opt.refine) {  // 1 deg in dip, 2 deg in direction, around the coarse best
    const int dip0 = static_cast<int>(best.dip_deg), az0 = static_cast<int>(best.dip_direction_deg);
    for (int dip = std::max(1, dip0 - 4); dip <= std::min(85, dip0 + 4); ++dip)
      for (int daz = -8; daz <= 8; daz += 2) try_direction(dip, (az0 + daz + 360) % 360);
  }
  if (best.found) {  // the share of w itself inside the best slab (the same projections as in the sweep)
    double in = 0;
    for (const std::size_t i : idx) {
      const double s = bn[0] * ps.x[i] + bn[1] * ps.y[i] + bn[2] * (ps.z[i] - zc);
      if (s >= s_lo && s <= s_hi) in += w[i];
    }
    best.rotation_share = in / w_sum;
  }
  return best;
}

BulgeProfile bulge_profile(const membrane::Membrane& mem, const core::Simulation& sim, double z_bot, double z_top) {
  BulgeProfile out;
  const double h = z_top - z_bot;
  if (!(h > 0)) return out;
  const auto& ps = sim.particles();
  const std::size_t cols = mem.grid().cols;
  for (std::size_t row = 0; row < mem.grid().rows; ++row) {
    const auto& g = mem.rows()[row].geom;
    if (g.z_mean < z_bot || g.z_mean > z_top) continue;
    double r = 0;
    for (std::size_t c = 0; c < cols; ++c) {
      const std::size_t q = mem.begin() + row * cols + c;
      r += std::sqrt((ps.x[q] - g.cx) * (ps.x[q] - g.cx) + (ps.y[q] - g.cy) * (ps.y[q] - g.cy));
    }
    out.z_rel.push_back((g.z_mean - z_bot) / h);
    out.radius.push_back(r / static_cast<double>(cols));
  }
  bulge_measures(out);
  return out;
}

void bulge_measures(BulgeProfile& out) {
  double mid = 0, ends = 0, n_ends = 0, lo = 0, n_lo = 0, hi = 0, n_hi = 0;
  std::array<double, 10> sum{}, cnt{};
  for (std::size_t k = 0; k < out.z_rel.size(); ++k) {
    const double z = out.z_rel[k], r = out.radius[k];
    if (!(z >= 0 && z <= 1)) continue;  // between the platens only (bulge_profile keeps no other)
    if (std::fabs(z - 0.5) <= 1.0 / 6) mid = std::max(mid, r);
    const bool in_lo = z >= 0.05 && z <= 0.2, in_hi = z >= 0.8 && z <= 0.95;  // the end windows
    if (in_lo || in_hi) ends += r, ++n_ends;  // summed in row order, so that `index` keeps its bits
    if (in_lo) lo += r, ++n_lo;
    if (in_hi) hi += r, ++n_hi;
    const auto t = std::min<std::size_t>(9, static_cast<std::size_t>(z * 10));
    sum[t] += r, cnt[t] += 1;
  }
  const double r_end = n_ends > 0 ? ends / n_ends : 0;
  const double r_wide = std::max(n_lo > 0 ? lo / n_lo : 0.0, n_hi > 0 ? hi / n_hi : 0.0);
  out.index = r_end > 0 ? mid / r_end : 0;
  out.barrel_index = r_wide > 0 ? mid / r_wide : 0;
  for (std::size_t t = 0; t < 10; ++t) out.tenths[t] = cnt[t] > 0 && r_end > 0 ? sum[t] / cnt[t] / r_end : 0;
}

std::vector<double> rotation_by_id(const core::ParticleStore& ps) {
  std::vector<double> out(3 * ps.size(), 0.0);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const std::size_t k = 3 * static_cast<std::size_t>(ps.id[i]);
    out[k] = ps.rot_x[i], out[k + 1] = ps.rot_y[i], out[k + 2] = ps.rot_z[i];
  }
  return out;
}

std::vector<double> rotation_since(const core::ParticleStore& ps, const std::vector<double>& rot0) {
  std::vector<double> out(ps.size(), 0.0);
  if (rot0.size() != 3 * ps.size()) return out;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const std::size_t k = 3 * static_cast<std::size_t>(ps.id[i]);  // by stable id: the store re-sorts
    const double dx = ps.rot_x[i] - rot0[k], dy = ps.rot_y[i] - rot0[k + 1], dz = ps.rot_z[i] - rot0[k + 2];
    out[i] = std::sqrt(dx * dx + dy * dy + dz * dz);
  }
  return out;
}

}  // namespace dem::scenarios
