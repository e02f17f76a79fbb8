// Per-row reductions of the membrane ring array (physics.md §4.11 step 1): mean height, perimeter,
// shoelace area, in-row gap, radial scatter, convexity and self-intersection. Each row is one
// contiguous span, summed serially in index order (deterministic).
#pragma once
#include <cmath>
#include <cstddef>
#include <vector>
#include "dem/kernels/simd.hpp"

namespace dem::membrane {

using dem::Real;

/// Geometry of one row polygon through the ball centres (xy projection; z from 3-D).
struct RowGeom {
  Real z_mean = 0;        ///< mean z of the row's balls [m]
  Real perimeter = 0;     ///< sum of |P_{j+1} - P_j| (cyclic) [m]
  Real area = 0;          ///< signed shoelace area (> 0 counter-clockwise) [m^2]
  Real r_mean = 0;        ///< mean ball radius [m]
  Real cx = 0, cy = 0;    ///< centroid of the ball centres [m]
  Real radial_scatter = 0;///< standard deviation of the centres' distance from (cx, cy) [m]
  Real radial_min = 0;    ///< smallest distance of a centre from (cx, cy) [m]
  Real max_gap = 0;       ///< max over neighbours of |x_{j+1} - x_j| - (r_j + r_{j+1}) (3-D) [m]
  Real mean_gap = 0;      ///< mean of the same (hoop extension, §4.11 step 6) [m]
  std::size_t max_gap_col = 0;
  bool is_convex = true;
  bool is_self_intersecting = false;
};

/// |(x, y)| without std::hypot's overflow care (costly, and membrane coordinates are O(0.1 m)).
inline Real norm2d(Real x, Real y) noexcept { return std::sqrt(x * x + y * y); }

/// Signed shoelace area of a closed polygon (cyclic), counter-clockwise positive.
inline Real shoelace_area(const Real* x, const Real* y, std::size_t n) noexcept {
  Real a = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t k = j + 1 == n ? 0 : j + 1;
    a += x[j] * y[k] - x[k] * y[j];
  }
  return 0.5 * a;
}

/// True if two non-adjacent segments of the polygon cross (O(n^2); only called for non-convex rows).
inline bool polygon_self_intersects(const Real* x, const Real* y, std::size_t n) noexcept {
  auto orient = [](Real ax, Real ay, Real bx, Real by, Real cx, Real cy) {
    return (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
  };
  for (std::size_t a = 0; a < n; ++a) {
    const std::size_t a2 = (a + 1) % n;
    for (std::size_t b = a + 2; b < n; ++b) {
      const std::size_t b2 = (b + 1) % n;
      if (b2 == a) continue;  // adjacent through the wrap
      const Real o1 = orient(x[a], y[a], x[a2], y[a2], x[b], y[b]);
      const Real o2 = orient(x[a], y[a], x[a2], y[a2], x[b2], y[b2]);
      const Real o3 = orient(x[b], y[b], x[b2], y[b2], x[a], y[a]);
      const Real o4 = orient(x[b], y[b], x[b2], y[b2], x[a2], y[a2]);
      if (((o1 > 0) != (o2 > 0)) && ((o3 > 0) != (o4 > 0)) && o1 != 0 && o2 != 0 && o3 != 0 && o4 != 0) return true;
    }
  }
  return false;
}

namespace detail {
/// Per-ball square roots of a row, elementwise (SIMD lanes where the neighbour is contiguous):
/// seg[j] = |P_k - P_j| in xy and gap[j] = |P_k - P_j| - (r_j + r_k), k = j + 1 cyclic.
inline void row_segments(const Real* x, const Real* y, const Real* z, const Real* r, std::size_t n, Real* seg,
                         Real* gap) noexcept {
  using B = kernels::RealBatch;
  std::size_t j = 0;
  for (; j + B::size < n; j += B::size) {
    const B dx = B::load_unaligned(x + j + 1) - B::load_unaligned(x + j);
    const B dy = B::load_unaligned(y + j + 1) - B::load_unaligned(y + j);
    const B dz = B::load_unaligned(z + j + 1) - B::load_unaligned(z + j);
    const B h2 = dx * dx + dy * dy;
    xsimd::sqrt(h2).store_unaligned(seg + j);
    (xsimd::sqrt(h2 + dz * dz) - (B::load_unaligned(r + j) + B::load_unaligned(r + j + 1))).store_unaligned(gap + j);
  }
  for (; j < n; ++j) {
    const std::size_t k = j + 1 == n ? 0 : j + 1;
    const Real dx = x[k] - x[j], dy = y[k] - y[j], dz = z[k] - z[j];
    const Real h2 = dx * dx + dy * dy;
    seg[j] = std::sqrt(h2);
    gap[j] = std::sqrt(h2 + dz * dz) - (r[j] + r[k]);
  }
}
/// dist[j] = |P_j - c| in xy, elementwise.
inline void row_distances(const Real* x, const Real* y, std::size_t n, Real cx, Real cy, Real* dist) noexcept {
  using B = kernels::RealBatch;
  std::size_t j = 0;
  for (; j + B::size <= n; j += B::size) {
    const B ux = B::load_unaligned(x + j) - B(cx), uy = B::load_unaligned(y + j) - B(cy);
    xsimd::sqrt(ux * ux + uy * uy).store_unaligned(dist + j);
  }
  for (; j < n; ++j) dist[j] = norm2d(x[j] - cx, y[j] - cy);
}
}  // namespace detail

/// Reduces one row of n balls (spans of the SoA arrays). Cost: ~30 flops and 3 sqrt per ball; the
/// square roots in SIMD lanes, the sums serial in index order.
inline RowGeom reduce_row(const Real* x, const Real* y, const Real* z, const Real* r, std::size_t n) noexcept {
  RowGeom g;
  thread_local std::vector<Real> buf;
  if (buf.size() < 2 * n) buf.resize(2 * n);
  Real* const seg = buf.data();
  Real* const gaps = buf.data() + n;
  detail::row_segments(x, y, z, r, n, seg, gaps);
  Real zs = 0, rs = 0, cx = 0, cy = 0, per = 0, gap_sum = 0;
  int turn_sign = 0;
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t k = j + 1 == n ? 0 : j + 1;
    const std::size_t m = k + 1 == n ? 0 : k + 1;
    zs += z[j], rs += r[j], cx += x[j], cy += y[j];
    const Real dx = x[k] - x[j], dy = y[k] - y[j];
    per += seg[j];
    const Real gap = gaps[j];
    gap_sum += gap;
    if (gap > g.max_gap || j == 0) g.max_gap = gap, g.max_gap_col = j;
    const Real turn = dx * (y[m] - y[k]) - dy * (x[m] - x[k]);
    const int sgn = turn > 0 ? 1 : (turn < 0 ? -1 : 0);
    if (sgn != 0) {
      if (turn_sign == 0) turn_sign = sgn;
      else if (sgn != turn_sign) g.is_convex = false;
    }
  }
  const Real inv_n = 1.0 / static_cast<Real>(n);
  g.z_mean = zs * inv_n, g.r_mean = rs * inv_n, g.cx = cx * inv_n, g.cy = cy * inv_n;
  g.perimeter = per;
  g.mean_gap = gap_sum * inv_n;
  g.area = shoelace_area(x, y, n);
  Real s1 = 0, s2 = 0;
  Real* const dist = seg;  // reused
  detail::row_distances(x, y, n, g.cx, g.cy, dist);
  g.radial_min = dist[0];
  bool azimuth_monotone = true;  // star-shaped about the centroid => simple polygon
  const bool ccw = g.area >= 0;
  for (std::size_t j = 0; j < n; ++j) {
    const std::size_t k = j + 1 == n ? 0 : j + 1;
    const Real ux = x[j] - g.cx, uy = y[j] - g.cy;
    const Real d = dist[j];
    s1 += d, s2 += d * d;
    g.radial_min = d < g.radial_min ? d : g.radial_min;
    const Real turn = ux * (y[k] - g.cy) - uy * (x[k] - g.cx);
    if (ccw ? turn <= 0 : turn >= 0) azimuth_monotone = false;
  }
  const Real mean = s1 * inv_n;
  g.radial_scatter = std::sqrt(std::max(Real(0), s2 * inv_n - mean * mean));
  // A row whose azimuth about its centroid increases monotonically is star-shaped, hence simple;
  // only the rare others pay the O(n^2) segment test (dented rows stay star-shaped).
  if (!g.is_convex && !azimuth_monotone) g.is_self_intersecting = polygon_self_intersects(x, y, n);
  return g;
}

/// Fallback polygon of a self-intersecting row: the balls' order by azimuth about (cx, cy).
/// Returns the permutation (positions into the row) that sorts them.
std::vector<std::size_t> azimuth_order(const Real* x, const Real* y, std::size_t n, Real cx, Real cy);

}  // namespace dem::membrane
