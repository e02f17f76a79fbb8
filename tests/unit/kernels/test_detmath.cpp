// The deterministic elementary functions (kernels/detmath.hpp) against libm: they replace sin, cos,
// atan2 (for sorting), cbrt and pow in everything that shapes a trajectory, so that no CPU-dependent
// libm variant can change a result (issue 14). Tolerances: the functions are exact as series or
// converged iterations, so only rounding is left, a few ulp (stated per case).
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include "dem/kernels/detmath.hpp"

using namespace dem;

namespace {
double ulps(double got, double want) {
  if (got == want) return 0;
  const double ulp = std::nextafter(std::fabs(want), INFINITY) - std::fabs(want);
  return std::fabs(got - want) / ulp;
}
}  // namespace

TEST_CASE("det::sin, det::cos within 4 ulp of libm on [-1e4, 1e4]; exact at 0", "[unit][detmath]") {
  // 4 ulp: the Taylor series to r^18 is exact to 1e-19 on |r| <= pi/4; the rest is the rounding of
  // ~20 operations and of the three-part reduction (k pi/2 exact to 2^-86 for |k| < 2^20).
  double worst = 0;
  for (int q = -200000; q <= 200000; ++q) {
    const double a = 1e4 * q / 200000.0 + 1e-7 * std::sin(q);
    const double s = std::sin(a), c = std::cos(a);
    if (std::fabs(s) > 1e-6) worst = std::max(worst, ulps(det::sin(a), s));
    if (std::fabs(c) > 1e-6) worst = std::max(worst, ulps(det::cos(a), c));
  }
  INFO("worst " << worst << " ulp");
  CHECK(worst <= 4);
  CHECK(det::sin(0.0) == 0.0);
  CHECK(det::cos(0.0) == 1.0);
  CHECK(std::isnan(det::sin(INFINITY)));
  CHECK(std::isnan(det::cos(NAN)));
  // the membrane's ring: 121 balls, sin(pi/121)
  CHECK(ulps(det::sin(std::numbers::pi / 121), std::sin(std::numbers::pi / 121)) <= 1);
}

TEST_CASE("det::pseudo_angle orders points as atan2 does", "[unit][detmath]") {
  std::vector<std::pair<double, double>> pts;
  for (int q = 0; q < 720; ++q) {
    const double th = -std::numbers::pi + 2 * std::numbers::pi * (q + 0.37) / 720.0;
    pts.emplace_back(0.03 * std::cos(th) * (1 + 0.1 * std::sin(5 * q)),
                     0.03 * std::sin(th) * (1 + 0.1 * std::sin(5 * q)));
  }
  for (std::size_t a = 0; a < pts.size(); ++a)
    for (std::size_t b = a + 1; b < pts.size(); b += 7) {
      const double ta = std::atan2(pts[a].second, pts[a].first), tb = std::atan2(pts[b].second, pts[b].first);
      const double pa = det::pseudo_angle(pts[a].second, pts[a].first),
                   pb = det::pseudo_angle(pts[b].second, pts[b].first);
      REQUIRE((ta < tb) == (pa < pb));
    }
  CHECK(det::pseudo_angle(0.0, 0.0) == 0.0);
}

TEST_CASE("det::cbrt, det::nth_root, det::pow_int within 2 ulp of libm", "[unit][detmath]") {
  // 2 ulp: Newton's iteration converges quadratically to the correctly rounded root's neighbourhood;
  // the last step's rounding leaves at most one or two ulp.
  double worst = 0;
  for (int e = -300; e <= 300; e += 7)
    for (double m : {0.5, 0.613, 0.75, 0.999, 1.0, 1.37, 1.9}) {
      const double x = std::ldexp(m, e);
      worst = std::max(worst, ulps(det::cbrt(x), std::cbrt(x)));
      worst = std::max(worst, ulps(det::cbrt(-x), std::cbrt(-x)));
    }
  INFO("cbrt worst " << worst << " ulp");
  CHECK(worst <= 2);
  CHECK(det::cbrt(0.0) == 0.0);
  CHECK(det::cbrt(27.0) == 3.0);
  double worst_root = 0;
  for (int n : {2, 3, 7, 50, 100})
    for (double x : {1e-9, 0.3, 1.0 / 0.7, 2.0, 1e6})
      worst_root = std::max(worst_root, ulps(det::nth_root(x, n), std::pow(x, 1.0 / n)));
  INFO("nth_root worst " << worst_root << " ulp");
  CHECK(worst_root <= 2);
  CHECK(det::pow_int(0.003, 4) == 0.003 * 0.003 * 0.003 * 0.003);
  CHECK(ulps(det::pow_int(0.003, 4), std::pow(0.003, 4)) <= 2);
}

TEST_CASE("det::log within 2 ulp of libm on (1e-300, 1e300); exact at 1", "[unit][detmath]") {
  // 2 ulp: the atanh series to s^23 is exact to 1e-19 on |s| <= 0.172 and e ln 2 is split so that
  // e * ln2_hi is exact; what is left is the rounding of ~30 operations.
  double worst = 0;
  for (int q = -30000; q <= 30000; ++q) {
    const double x = std::pow(10.0, q / 100.0) * (1 + 1e-3 * std::sin(q));
    if (std::fabs(std::log(x)) > 1e-3) worst = std::max(worst, ulps(det::log(x), std::log(x)));
  }
  for (double e : {0.1, 0.3, 0.5, 0.7, 0.9, 0.99, 0.999999}) worst = std::max(worst, ulps(det::log(e), std::log(e)));
  INFO("worst " << worst << " ulp");
  CHECK(worst <= 2);
  CHECK(det::log(1.0) == 0.0);
  CHECK(std::isnan(det::log(0.0)));
  CHECK(std::isnan(det::log(-1.0)));
  CHECK(det::log(HUGE_VAL) == HUGE_VAL);
}
