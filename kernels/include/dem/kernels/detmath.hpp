// Deterministic elementary functions: the same bits on every CPU and every ISA (docs/determinism.md).
// glibc selects variants of sin, cos, atan2, exp, log and pow by CPU features (FMA or not), and
// none of them is guaranteed correctly rounded, so a libm call in the trajectory can give another
// result on another machine. These use only +, -, *, / and sqrt (IEEE, correctly rounded), frexp
// and ldexp (exact), in a fixed order, built with -ffp-contract=off: one result everywhere. They are
// accurate to a few ulp (tests/unit/kernels/test_detmath.cpp), which is all the trajectory needs.
#pragma once
#include <cmath>
#include <cstdint>
#include <limits>

namespace dem::det {

using Real = double;

namespace detail {
/// pi/2 in three parts (Cody-Waite): P1 and P2 have 33 significant bits, so k * P1 and k * P2 are
/// exact for |k| < 2^20 (|angle| < 1.6e6 rad); beyond that the reduction loses accuracy, not
/// determinism.
inline constexpr Real kPio2_1 = 0x1.921fb544p+0;
inline constexpr Real kPio2_2 = 0x1.0b4611a6p-34;
inline constexpr Real kPio2_3 = 0x1.3198a2e037073p-69;
inline constexpr Real kTwoOverPi = 0x1.45f306dc9c883p-1;
/// Rounds to the nearest integer (ties to even) for |v| < 2^51 with two IEEE additions.
inline Real round_nearest(Real v) noexcept {
  constexpr Real magic = 0x1.8p52;
  return (v + magic) - magic;
}
}  // namespace detail

/// sin and cos of r, |r| <= pi/4 (Taylor, Horner form, reciprocal factorial ratios as factors).
inline void sincos_reduced(Real r, Real& s, Real& c) noexcept {
  const Real r2 = r * r;
  // sin r = r (1 - r2/(2*3) (1 - r2/(4*5) (1 - r2/(6*7) (... (1 - r2/(16*17))))))
  Real ps = 1 - r2 * (1.0 / (16 * 17));
  ps = 1 - r2 * (1.0 / (14 * 15)) * ps;
  ps = 1 - r2 * (1.0 / (12 * 13)) * ps;
  ps = 1 - r2 * (1.0 / (10 * 11)) * ps;
  ps = 1 - r2 * (1.0 / (8 * 9)) * ps;
  ps = 1 - r2 * (1.0 / (6 * 7)) * ps;
  ps = 1 - r2 * (1.0 / (4 * 5)) * ps;
  ps = 1 - r2 * (1.0 / (2 * 3)) * ps;
  s = r * ps;
  // cos r = 1 - r2/(1*2) (1 - r2/(3*4) (... (1 - r2/(17*18))))
  Real pc = 1 - r2 * (1.0 / (17 * 18));
  pc = 1 - r2 * (1.0 / (15 * 16)) * pc;
  pc = 1 - r2 * (1.0 / (13 * 14)) * pc;
  pc = 1 - r2 * (1.0 / (11 * 12)) * pc;
  pc = 1 - r2 * (1.0 / (9 * 10)) * pc;
  pc = 1 - r2 * (1.0 / (7 * 8)) * pc;
  pc = 1 - r2 * (1.0 / (5 * 6)) * pc;
  pc = 1 - r2 * (1.0 / (3 * 4)) * pc;
  c = 1 - r2 * 0.5 * pc;
}

/// sin a and cos a for any finite a (NaN for inf or NaN): a = k pi/2 + r with |r| <= pi/4.
inline void sincos(Real a, Real& s, Real& c) noexcept {
  if (!(std::fabs(a) < 1e15)) {  // inf, NaN, or too large to reduce meaningfully
    s = c = std::numeric_limits<Real>::quiet_NaN();
    if (std::fabs(a) < std::numeric_limits<Real>::infinity()) s = c = 0;  // huge but finite: no information left
    return;
  }
  const Real k = detail::round_nearest(a * detail::kTwoOverPi);
  const Real r = ((a - k * detail::kPio2_1) - k * detail::kPio2_2) - k * detail::kPio2_3;
  Real sr = 0, cr = 0;
  sincos_reduced(r, sr, cr);
  const auto q = static_cast<std::int64_t>(k) & 3;
  if (q == 0) s = sr, c = cr;
  else if (q == 1) s = cr, c = -sr;
  else if (q == 2) s = -sr, c = -cr;
  else s = -cr, c = sr;
}
inline Real sin(Real a) noexcept {
  Real s = 0, c = 0;
  sincos(a, s, c);
  return s;
}
inline Real cos(Real a) noexcept {
  Real s = 0, c = 0;
  sincos(a, s, c);
  return c;
}

/// A pseudo-angle of (x, y): a strictly increasing function of atan2(y, x) on (-pi, pi], with
/// values in (-2, 2], exact arithmetic apart from one division. For sorting by azimuth only; 0 at
/// the origin.
inline Real pseudo_angle(Real y, Real x) noexcept {
  const Real s = std::fabs(x) + std::fabs(y);
  if (!(s > 0)) return 0;
  const Real p = y / s;  // in [-1, 1]
  if (x >= 0) return p;
  return y >= 0 ? 2 - p : -2 - p;
}

/// Cube root of x (any sign; 0, inf, NaN pass through): frexp's binary exponent divided by 3 for
/// the start, then Newton's iteration a fixed number of times and one last correction.
inline Real cbrt(Real x) noexcept {
  if (x == 0 || !std::isfinite(x)) return x;
  const bool neg = x < 0;
  const Real ax = neg ? -x : x;
  int e = 0;
  const Real m = std::frexp(ax, &e);  // ax = m 2^e, m in [0.5, 1)
  int e3 = e / 3, rem = e - 3 * e3;
  if (rem < 0) rem += 3, e3 -= 1;
  // y0 ~ cbrt(m 2^rem) in [0.79, 1.59]: a linear fit, within 10 %.
  const Real mr = std::ldexp(m, rem);  // in [0.5, 4)
  Real y = std::ldexp(0.6 + 0.25 * mr, e3);
  for (int it = 0; it < 6; ++it) y = y - (y * y * y - ax) / (3 * y * y);  // quadratic convergence
  return neg ? -y : y;
}

/// x^n for an integer n >= 0 by repeated multiplication, left to right.
inline Real pow_int(Real x, int n) noexcept {
  Real p = 1;
  for (int i = 0; i < n; ++i) p *= x;
  return p;
}

/// The n-th root of x > 0 (n >= 1) by Newton's iteration on y^n = x from above: f(y) = y^n - x is
/// convex and increasing, so from a start y0 >= the root every step decreases y without overshoot
/// until rounding stops it (then the iteration ends: the same count on every machine). The start is
/// 2^ceil(e / n) for x = m 2^e, within a factor 2^(1 + 1/n) of the root.
inline Real nth_root(Real x, int n) noexcept {
  if (n == 1) return x;
  if (!(x > 0) || !std::isfinite(x) || n < 1) return std::numeric_limits<Real>::quiet_NaN();
  int e = 0;
  std::frexp(x, &e);
  const int ce = e >= 0 ? (e + n - 1) / n : -((-e) / n);  // ceil(e / n)
  Real y = std::ldexp(1.0, ce);
  const Real inv_n = 1.0 / static_cast<Real>(n);
  for (int it = 0; it < 100000; ++it) {
    const Real yn1 = pow_int(y, n - 1);
    const Real next = y - (yn1 * y - x) / yn1 * inv_n;
    if (!(next < y)) break;  // converged: rounding stops the descent
    y = next;
  }
  return y;
}

/// Natural logarithm of x > 0 (NaN for x <= 0 or NaN, x for +inf): x = m 2^e with m in
/// [sqrt(1/2), sqrt(2)), log m = 2 atanh(s), s = (m - 1)/(m + 1), |s| <= 0.172, by its series to s^23
/// (the next term is below 1e-19 of the sum), plus e ln 2 in two parts (hi has 32 significant bits,
/// so e * hi is exact). Used for set-up constants (the damping ratio of a restitution coefficient).
inline Real log(Real x) noexcept {
  if (!(x > 0)) return std::numeric_limits<Real>::quiet_NaN();
  if (!std::isfinite(x)) return x;
  int e = 0;
  Real m = std::frexp(x, &e);                    // m in [0.5, 1)
  if (m < 0x1.6a09e667f3bcdp-1) m *= 2, e -= 1;  // sqrt(1/2)
  const Real s = (m - 1) / (m + 1), t = s * s;
  Real p = 1.0 / 23;
  for (int k = 21; k >= 1; k -= 2) p = 1.0 / k + t * p;
  constexpr Real ln2_hi = 0x1.62e42fefp-1, ln2_lo = 0x1.473de6af278edp-34;
  const Real de = static_cast<Real>(e);
  return de * ln2_hi + (de * ln2_lo + 2 * s * p);
}

}  // namespace dem::det
