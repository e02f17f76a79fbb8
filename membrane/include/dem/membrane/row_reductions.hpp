// Per-row reductions of the membrane ring array (docs/model.md §4.11 step 1): mean height, perimeter,
// shoelace area, in-row gap, radial scatter, convexity and self-intersection. Each row is one
// contiguous span, summed serially in index order (deterministic).
#pragma once
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <vector>
#include "dem/kernels/simd.hpp"

namespace dem::membrane {

using dem::Real;

/// Geometry of one row polygon through the ball centres (xy projection; z from 3-D).
struct RowGeom {
  Real z_mean = 0;          ///< mean z of the row's balls [m]
  Real perimeter = 0;       ///< sum of |P_{j+1} - P_j| (cyclic) [m]
  Real area = 0;            ///< signed shoelace area (> 0 counter-clockwise) [m^2]
  Real r_mean = 0;          ///< mean ball radius [m]
  Real cx = 0, cy = 0;      ///< centroid of the ball centres [m]
  Real radial_scatter = 0;  ///< standard deviation of the centres' distance from (cx, cy) [m]
  Real radial_min = 0;      ///< smallest distance of a centre from (cx, cy) [m]
  Real max_gap = 0;         ///< max over neighbours of |x_{j+1} - x_j| - (r_j + r_{j+1}) (3-D) [m]
  Real mean_gap = 0;        ///< mean of the same (hoop extension, §4.11 step 6) [m]
  std::size_t max_gap_col = 0;
  bool is_convex = true;
  bool is_self_intersecting = false;
  /// Checkpoint fields (core/archive.hpp).
  template <class V> void fields(V& v) {
    v("z_mean", z_mean), v("perimeter", perimeter), v("area", area), v("r_mean", r_mean), v("cx", cx), v("cy", cy);
    v("radial_scatter", radial_scatter), v("radial_min", radial_min), v("max_gap", max_gap), v("mean_gap", mean_gap);
    v("max_gap_col", max_gap_col), v("is_convex", is_convex), v("is_self_intersecting", is_self_intersecting);
  }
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

/// Reduces one row of n balls (spans of the SoA arrays). Cost: ~40 flops and 3 sqrt per ball.
/// Lane blocks of kernels::kLanes balls (ball j in virtual lane j % kLanes, T of any width holding
/// the lanes in kLanes / W parts), then a scalar tail (the last balls, whose neighbours wrap); the
/// lanes are combined in the one fixed tree and the tail added last, so the result is the same for
/// every SIMD width (and the scalar build). Deterministic, independent of threads; differs from a
/// serial sum only by round-off.
template <class T = kernels::RealBatch>
inline RowGeom reduce_row(const Real* x, const Real* y, const Real* z, const Real* r, std::size_t n) noexcept {
  namespace k = dem::kernels;
  using k::LaneSums;
  using k::load;
  using k::store;
  constexpr std::size_t V = k::kLanes, W = k::lanes_of<T>, P = LaneSums<T>::kParts;
  RowGeom g;
  thread_local std::vector<Real> gap_buf;
  if (gap_buf.size() < n) gap_buf.resize(n);
  Real* const gaps = gap_buf.data();
  // Pass 1: sums of z, r, x, y, segment lengths, gaps and shoelace terms; gap maximum; turn signs.
  LaneSums<T> zs, rs, sx, sy, per, gsum, ar;
  T gmax(-std::numeric_limits<Real>::infinity());
  bool pos = false, neg = false;
  std::size_t j = 0;
  for (; j + V + 1 < n; j += V) {  // neighbours j + 1 and j + 2 of every lane without wrap
    for (std::size_t q = 0; q < P; ++q) {
      const std::size_t i = j + q * W;
      const T xj = load<T>(x + i), xk = load<T>(x + i + 1), xm = load<T>(x + i + 2);
      const T yj = load<T>(y + i), yk = load<T>(y + i + 1), ym = load<T>(y + i + 2);
      const T zj = load<T>(z + i), zk = load<T>(z + i + 1);
      const T rj = load<T>(r + i), rk = load<T>(r + i + 1);
      zs.part[q] += zj, rs.part[q] += rj, sx.part[q] += xj, sy.part[q] += yj;
      const T dx = xk - xj, dy = yk - yj, dz = zk - zj;
      const T h2 = dx * dx + dy * dy;
      per.part[q] += k::vsqrt(h2);
      const T gap = k::vsqrt(h2 + dz * dz) - (rj + rk);
      store<T>(gaps + i, gap);
      gsum.part[q] += gap;
      gmax = k::vmax(gmax, gap);
      const T turn = dx * (ym - yk) - dy * (xm - xk);
      pos = pos || k::any_lane(turn > T(0));
      neg = neg || k::any_lane(turn < T(0));
      ar.part[q] += xj * yk - xk * yj;
    }
  }
  Real zs1 = 0, rs1 = 0, sx1 = 0, sy1 = 0, per1 = 0, gsum1 = 0, ar1 = 0;
  Real gmax1 = j > 0 ? k::lane_max(gmax) : -std::numeric_limits<Real>::infinity();
  for (; j < n; ++j) {
    const std::size_t kq = j + 1 == n ? 0 : j + 1;
    const std::size_t m = kq + 1 == n ? 0 : kq + 1;
    zs1 += z[j], rs1 += r[j], sx1 += x[j], sy1 += y[j];
    const Real dx = x[kq] - x[j], dy = y[kq] - y[j], dz = z[kq] - z[j];
    const Real h2 = dx * dx + dy * dy;
    per1 += std::sqrt(h2);
    const Real gap = std::sqrt(h2 + dz * dz) - (r[j] + r[kq]);
    gaps[j] = gap;
    gsum1 += gap;
    gmax1 = gap > gmax1 ? gap : gmax1;
    const Real turn = dx * (y[m] - y[kq]) - dy * (x[m] - x[kq]);
    pos = pos || turn > 0;
    neg = neg || turn < 0;
    ar1 += x[j] * y[kq] - x[kq] * y[j];
  }
  const Real inv_n = 1.0 / static_cast<Real>(n);
  g.z_mean = (zs.sum() + zs1) * inv_n, g.r_mean = (rs.sum() + rs1) * inv_n;
  g.cx = (sx.sum() + sx1) * inv_n, g.cy = (sy.sum() + sy1) * inv_n;
  g.perimeter = per.sum() + per1;
  g.mean_gap = (gsum.sum() + gsum1) * inv_n;
  g.area = 0.5 * (ar.sum() + ar1);
  g.is_convex = !(pos && neg);
  g.max_gap = gmax1, g.max_gap_col = 0;
  for (std::size_t q = 0; q < n; ++q)
    if (gaps[q] == gmax1) {  // the first column with the largest gap
      g.max_gap_col = q;
      break;
    }
  // Pass 2: distances from the centroid (mean, scatter, minimum) and the star-shape test.
  const bool ccw = g.area >= 0;
  const Real cx = g.cx, cy = g.cy;
  LaneSums<T> s1, s2;
  T dmin(std::numeric_limits<Real>::infinity());
  bool azimuth_monotone = true;  // star-shaped about the centroid => simple polygon
  j = 0;
  for (; j + V < n; j += V) {  // neighbour j + 1 without wrap
    for (std::size_t q = 0; q < P; ++q) {
      const std::size_t i = j + q * W;
      const T ux = load<T>(x + i) - T(cx), uy = load<T>(y + i) - T(cy);
      const T vx = load<T>(x + i + 1) - T(cx), vy = load<T>(y + i + 1) - T(cy);
      const T d = k::vsqrt(ux * ux + uy * uy);
      s1.part[q] += d, s2.part[q] += d * d;
      dmin = k::vmin(dmin, d);
      const T turn = ux * vy - uy * vx;
      if (k::any_lane(ccw ? turn <= T(0) : turn >= T(0))) azimuth_monotone = false;
    }
  }
  Real s11 = 0, s21 = 0, dmin1 = k::lane_min(dmin);
  for (; j < n; ++j) {
    const std::size_t kq = j + 1 == n ? 0 : j + 1;
    const Real ux = x[j] - cx, uy = y[j] - cy;
    const Real d = norm2d(ux, uy);
    s11 += d, s21 += d * d;
    dmin1 = d < dmin1 ? d : dmin1;
    const Real turn = ux * (y[kq] - cy) - uy * (x[kq] - cx);
    if (ccw ? turn <= 0 : turn >= 0) azimuth_monotone = false;
  }
  g.radial_min = dmin1;
  const Real mean = (s1.sum() + s11) * inv_n;
  g.radial_scatter = std::sqrt(std::max(Real(0), (s2.sum() + s21) * inv_n - mean * mean));
  // A row whose azimuth about its centroid increases monotonically is star-shaped, hence simple;
  // only the rare others pay the O(n^2) segment test (dented rows stay star-shaped).
  if (!g.is_convex && !azimuth_monotone) g.is_self_intersecting = polygon_self_intersects(x, y, n);
  return g;
}

/// Fallback polygon of a self-intersecting row: the balls' order by azimuth about (cx, cy).
/// Returns the permutation (positions into the row) that sorts them.
std::vector<std::size_t> azimuth_order(const Real* x, const Real* y, std::size_t n, Real cx, Real cy);

/// A point of the membrane's local geometry [m].
struct P3 {
  Real x = 0, y = 0, z = 0;
};

/// The penetration monitor's measure at one membrane ball `b` and a sample sphere centre `s` touching it
/// (docs/model.md §7 case 5) [m]: how far s lies beyond the sleeve at b on the sample's side, > 0 when the
/// sphere is outside the sleeve there (the ball has entered the sample). It is the depth of s beyond the
/// local sheet plane, along the lattice normal (e - w) x (u - d), from the in-row neighbours w, e (columns
/// c -+ 1) and the means u, d of the two up and two down neighbours. The ring array is generated
/// counter-clockwise with rows upward, so that normal points outward by construction and keeps to the
/// sheet's own outer side as the sheet tilts. (Oriented away from the row's centre instead, as until
/// 2026-12-17, it flipped where a fold tilts the sheet past horizontal, and a sphere resting on the fold
/// from above read 1.9 mm outside: fig7_p12's stops at 11 and 13.7 % strain.)
/// A sphere is judged by the plane of the ball over whose patch its centre lies: its offset along the
/// sheet from b must be within the ball's own spacing, h = max(|e - w|, |u - d|) / 2 (about one neighbour
/// distance); otherwise it is not tested here (-inf). A sphere touching b from above or below lies over
/// the next rows, where a plane tilted by a wrinkle or a fold reads it as beyond by (offset x tilt):
/// 0.13 mm for a sphere 2.0 mm below a ball whose sheet tilts by 8 degrees (fig7_p8, 14.0 %), 0.106 mm
/// for one 1.70 mm above a fold tilted 45 degrees (fig7_p12, 13.6 %), both inside the sleeve. A sphere
/// pushing out between balls lies over their patches, and theirs judge it.
/// Where the rows at b are out of order in height (u below d: the sleeve folded over itself at b, rows
/// having slid past each other as it shortens), the lattice normal of that reversed layer points into
/// the sample and b is not tested (-inf): fig7_p8 at 14.3 %, a ball of such a layer read a sphere
/// inside the sleeve as 1.98 mm beyond it.
/// Returns -inf for a degenerate patch (coincident neighbours).
inline Real sheet_depth(const P3& b, const P3& s, const P3& w, const P3& e, const P3& u, const P3& d) noexcept {
  const Real t1x = e.x - w.x, t1y = e.y - w.y, t1z = e.z - w.z;
  const Real t2x = u.x - d.x, t2y = u.y - d.y, t2z = u.z - d.z;
  const Real nx = t1y * t2z - t1z * t2y, ny = t1z * t2x - t1x * t2z, nz = t1x * t2y - t1y * t2x;
  const Real nn = std::sqrt(nx * nx + ny * ny + nz * nz);
  if (!(nn > 0) || !(t2z > 0)) return -std::numeric_limits<Real>::infinity();
  const Real sx = s.x - b.x, sy = s.y - b.y, sz = s.z - b.z;
  const Real depth = (sx * nx + sy * ny + sz * nz) / nn;
  const Real h2 = 0.25 * std::max(t1x * t1x + t1y * t1y + t1z * t1z, t2x * t2x + t2y * t2y + t2z * t2z);
  if (sx * sx + sy * sy + sz * sz - depth * depth > h2) return -std::numeric_limits<Real>::infinity();
  return depth;
}

}  // namespace dem::membrane
