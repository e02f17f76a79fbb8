// docs/model.md §6 case 14 (membrane geometry without dynamics), equal split and direction, dented
// and self-intersecting rows.
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <numbers>
#include "support/membrane_scenes.hpp"

using namespace dem;
using namespace dem::test;
using membrane::AreaConvention;

namespace {
membrane::MembraneParams static_params() {
  membrane::MembraneParams mp = membrane::legacy_defaults();  // the engine defaults these tests were written on
  mp.hoop_relief = false;  // geometry tests move balls by hand; relief would react to it
  mp.has_skirts = false;
  return mp;
}
// Puts every membrane ball at radius r(z) around the axis, keeping its azimuth and height.
template <class F> void reshape(MembraneScene& s, F r_of_z) {
  auto& ps = s.sim->particles();
  for (std::size_t i = s.mem->begin(); i < s.mem->begin() + s.mem->n_balls(); ++i) {
    const Real th = std::atan2(ps.y[i], ps.x[i]);
    const Real r = r_of_z(ps.z[i]);
    ps.x[i] = r * std::cos(th), ps.y[i] = r * std::sin(th);
  }
}
Real polygon_area(Real r, std::size_t n) {
  return 0.5 * static_cast<Real>(n) * r * r * std::sin(2 * std::numbers::pi / static_cast<Real>(n));
}
}  // namespace

TEST_CASE("membrane generation: reference counts and hexagonal ring array", "[unit][membrane]") {
  auto s = make_membrane_scene(static_params(), false);
  const auto& m = *s.mem;
  CHECK(m.grid().cols == 121);  // docs/model.md §2.1
  CHECK(m.grid().rows == 105);
  // Tangent to the sample and stress-free: neighbours in a row exactly touch; the diameter is 2/3 of
  // d_min trimmed by < 0.1 % to close the ring.
  CHECK(m.centre_radius() == Approx(0.025 + m.ball_radius0()).epsilon(1e-15));
  CHECK(2 * m.centre_radius() * std::sin(std::numbers::pi / 121) == Approx(2 * m.ball_radius0()).epsilon(1e-14));
  CHECK(2 * m.ball_radius0() == Approx(0.002 * 2 / 3).epsilon(1e-3));
  CHECK(m.ring_bonds().size() == 121 * 105 + 2 * 121 * 104);  // in-row + two hexagonal up-neighbours
  CHECK(m.ring_bonds().n_intact() == m.ring_bonds().size());
  CHECK(s.bonds->size() == 0);  // the membrane's bonds live in its ring kernel, not in the bond store
  // Contiguous row-major block: row r, col c at begin + r * cols + c, odd rows offset half a pitch.
  const auto& ps = s.sim->particles();
  const std::size_t b = m.begin();
  const Real th0 = std::atan2(ps.y[b], ps.x[b]), th1 = std::atan2(ps.y[b + 121], ps.x[b + 121]);
  CHECK(th1 - th0 == Approx(std::numbers::pi / 121).epsilon(1e-12));
  CHECK(ps.z[b + 121] - ps.z[b] > 0);
}

TEST_CASE("case 14: perfect cylinder: perimeter and area to machine precision, volume = A H", "[unit][membrane]") {
  auto s = make_membrane_scene(static_params(), false);
  const auto& m = *s.mem;
  const std::size_t n = m.grid().cols;
  const Real rc = m.centre_radius();
  const Real L = 2 * static_cast<Real>(n) * rc * std::sin(std::numbers::pi / static_cast<Real>(n));
  const Real A = polygon_area(rc, n);
  for (const auto& row : m.rows()) {
    // Machine precision: 121 terms of O(1e-3) summed, so a few ulp times n.
    CHECK(row.geom.perimeter == Approx(L).epsilon(1e-13));
    CHECK(row.geom.area == Approx(A).epsilon(1e-13));
  }
  CHECK(m.volume(AreaConvention::centre) == Approx(A * 0.1).epsilon(1e-12));
  CHECK(A == Approx(0.002).epsilon(0.04));
  // The lateral area 2 pi r_inner H: the inner section of the polygon of centres offset by the ball
  // radius, its equivalent radius; for 121 sides within 1e-3 of the sample's radius 0.025 m.
  const Real rm = m.ball_radius0(), a_in = A - L * rm + std::numbers::pi * rm * rm;
  CHECK(m.lateral_area() == Approx(2 * std::numbers::pi * std::sqrt(a_in / std::numbers::pi) * 0.1).epsilon(1e-12));
  CHECK(m.lateral_area() ==
        Approx(2 * std::numbers::pi * 0.025 * 0.1).epsilon(1e-3));  // the paper's "initial row area ~ 0.002 m^2"
}

TEST_CASE("case 14: barrel volume, row vertical forces p dA/dz dz, sum F_z = 0", "[unit][membrane]") {
  auto mp = static_params();
  auto s = make_membrane_scene(mp, false);
  const Real R = s.mem->centre_radius(), a = 0.005, H = 0.1;
  const std::size_t n = s.mem->grid().cols;
  auto r_of_z = [&](Real z) { return R + a * std::sin(std::numbers::pi * z / H); };
  reshape(s, r_of_z);
  s.mem->set_pressure(1e6);
  s.mem->update();
  // Exact volume of the polygonal barrel: integral of (n/2) sin(2 pi/n) r(z)^2 over [0, H].
  const Real c = polygon_area(1.0, n);
  const Real v_exact = c * (R * R * H + 4 * R * a * H / std::numbers::pi + 0.5 * a * a * H);
  CHECK(s.mem->volume(AreaConvention::centre) == Approx(v_exact).epsilon(1e-3));
  {
    // The lateral area (the sigma3 contact measure's denominator): integral of 2 pi r_inner(z) dz,
    // r_inner the equivalent radius of the inner section; to 1e-3 like the volume (row quadrature).
    const Real rm = s.mem->ball_radius0();
    Real a_exact = 0;
    const int m = 4000;
    for (int k = 0; k < m; ++k) {
      const Real r = r_of_z((k + 0.5) * H / m);
      const Real ain = c * r * r -
                       2 * static_cast<Real>(n) * r * std::sin(std::numbers::pi / static_cast<Real>(n)) * rm +
                       std::numbers::pi * rm * rm;
      a_exact += 2 * std::numbers::pi * std::sqrt(ain / std::numbers::pi) * H / m;
    }
    CHECK(s.mem->lateral_area() == Approx(a_exact).epsilon(1e-3));
    // and not the initial cylinder's (the measure schema 1 used): the barrel adds ~ 2 a / (pi R).
    CHECK(s.mem->lateral_area() > 1.1 * 2 * std::numbers::pi * (R - rm) * H);
  }
  Real sum_fz = 0, max_fz = 0, max_err = 0;
  for (std::size_t k = 1; k + 1 < s.mem->rows().size(); ++k) {
    const auto& row = s.mem->rows()[k];
    if (row.thickness <= 0) continue;
    const Real z = row.geom.z_mean;
    const Real dAdz = c * 2 * r_of_z(z) * a * std::numbers::pi / H * std::cos(std::numbers::pi * z / H);
    max_err = std::max(max_err, std::fabs(row.f_z - 1e6 * dAdz * row.thickness));
    max_fz = std::max(max_fz, std::fabs(row.f_z));
    sum_fz += row.f_z;
  }
  // Rows next to the platens have clipped bands; the central-difference error is O(dz^2).
  CHECK(max_err < 0.01 * max_fz);
  CHECK(std::fabs(sum_fz) < 1e-9 * max_fz);  // telescopes to p [A(z_top) - A(z_bot)] = 0
}

TEST_CASE("case 14: cone gives sum F_z = p (A_top - A_bot) exactly", "[unit][membrane]") {
  auto s = make_membrane_scene(static_params(), false);
  const Real R = s.mem->centre_radius(), H = 0.1, slope = 0.05;
  const std::size_t n = s.mem->grid().cols;
  reshape(s, [&](Real z) { return R + slope * z; });
  s.mem->set_pressure(2e6);
  s.mem->update();
  Real sum_fz = 0;
  for (const auto& row : s.mem->rows()) sum_fz += row.f_z;
  // A(z) is quadratic in z, interpolated linearly between rows: exact at rows, so compare with the
  // interpolated end areas the band construction uses (what "exactly" means here).
  const auto& rows = s.mem->rows();
  auto interp = [&](Real z) {
    std::size_t k = 0;
    while (rows[k + 1].geom.z_mean < z) ++k;
    const Real t = (z - rows[k].geom.z_mean) / (rows[k + 1].geom.z_mean - rows[k].geom.z_mean);
    return rows[k].geom.area + t * (rows[k + 1].geom.area - rows[k].geom.area);
  };
  CHECK(sum_fz == Approx(2e6 * (interp(H) - interp(0.0))).epsilon(1e-12));
  CHECK(sum_fz == Approx(2e6 * (polygon_area(R + slope * H, n) - polygon_area(R, n))).epsilon(1e-3));
}

TEST_CASE("pressure: equal split, row total p L t exactly, radial directions on a circle", "[unit][membrane]") {
  auto s = make_membrane_scene(static_params(), false);
  const Real p = 1e6;
  s.mem->set_pressure(p);
  auto& ps = s.sim->particles();
  for (std::size_t i = 0; i < ps.size(); ++i) ps.ax[i] = ps.ay[i] = ps.az[i] = 0;
  s.mem->update();
  const std::size_t n = s.mem->grid().cols;
  Real max_angle = 0;
  for (std::size_t k = 0; k < s.mem->rows().size(); ++k) {
    const auto& row = s.mem->rows()[k];
    if (row.thickness <= 0) continue;
    const std::size_t o = s.mem->begin() + k * n;
    Real total = 0;
    const Real f0 = std::hypot(ps.ax[o], ps.ay[o]);
    for (std::size_t j = 0; j < n; ++j) {
      const Real f = std::hypot(ps.ax[o + j], ps.ay[o + j]);
      CHECK(f == Approx(f0).epsilon(1e-12));
      total += f;
      // Direction: opposite to the radial unit vector.
      const Real cosang =
          -(ps.ax[o + j] * ps.x[o + j] + ps.ay[o + j] * ps.y[o + j]) / (f * std::hypot(ps.x[o + j], ps.y[o + j]));
      max_angle = std::max(max_angle, std::acos(std::min(Real(1), cosang)));
      CHECK(ps.az[o + j] == Approx(0).margin(1e-12 * f0));
    }
    CHECK(total == Approx(p * row.geom.perimeter * row.thickness).epsilon(1e-12));
  }
  CHECK(max_angle < 1e-6);
}

TEST_CASE("dented (non-convex) row: sane area, inward normals", "[unit][membrane]") {
  auto s = make_membrane_scene(static_params(), false);
  auto& ps = s.sim->particles();
  const std::size_t n = s.mem->grid().cols, k = 50, o = s.mem->begin() + k * n;
  // Push 9 consecutive balls 3 mm inward.
  for (std::size_t j = 20; j < 29; ++j) {
    const Real r = std::hypot(ps.x[o + j], ps.y[o + j]);
    ps.x[o + j] *= (r - 0.003) / r, ps.y[o + j] *= (r - 0.003) / r;
  }
  s.mem->set_pressure(1e6);
  for (std::size_t i = 0; i < ps.size(); ++i) ps.ax[i] = ps.ay[i] = 0;
  s.mem->update();
  const auto& row = s.mem->rows()[k];
  CHECK_FALSE(row.geom.is_convex);
  CHECK_FALSE(row.geom.is_self_intersecting);
  CHECK(row.geom.area > 0.95 * 0.00207);  // lost a small sliver only
  CHECK(row.geom.area < 0.00207);
  // Every force points into the polygon: a small step along it from the ball stays inside.
  for (std::size_t j = 0; j < n; ++j) {
    const Real f = std::hypot(ps.ax[o + j], ps.ay[o + j]);
    const Real px = ps.x[o + j] + 1e-4 * ps.ax[o + j] / f, py = ps.y[o + j] + 1e-4 * ps.ay[o + j] / f;
    bool inside = false;
    for (std::size_t a = 0, b = n - 1; a < n; b = a++)
      if ((ps.y[o + a] > py) != (ps.y[o + b] > py) &&
          px < (ps.x[o + b] - ps.x[o + a]) * (py - ps.y[o + a]) / (ps.y[o + b] - ps.y[o + a]) + ps.x[o + a])
        inside = !inside;
    CHECK(inside);
  }
}

TEST_CASE("self-intersecting row: detected, fallback polygon keeps the area sane", "[unit][membrane]") {
  auto s = make_membrane_scene(static_params(), false);
  auto& ps = s.sim->particles();
  const std::size_t n = s.mem->grid().cols, k = 40, o = s.mem->begin() + k * n;
  std::swap(ps.x[o + 10], ps.x[o + 14]);  // a bow tie in the ring order
  std::swap(ps.y[o + 10], ps.y[o + 14]);
  s.mem->update_geometry();
  const auto& row = s.mem->rows()[k];
  CHECK(row.geom.is_self_intersecting);
  CHECK(row.uses_fallback);
  CHECK(row.geom.area == Approx(polygon_area(s.mem->centre_radius(), n)).epsilon(1e-12));
  const auto events = s.mem->check_health();
  bool flagged = false;
  for (const auto& e : events) flagged |= e.kind == membrane::MonitorEvent::self_intersection && e.row == k;
  CHECK(flagged);
}

TEST_CASE(
    "load_overhang (D3 alternative): rows beyond the platens pressed over their whole band, "
    "the rows on the sample and the volume unchanged",
    "[unit][membrane]") {
  // On the perfect cylinder every row's band is the row pitch dz. Reference: only rows whose clipped
  // band is > 0 are loaded. With load_overhang every row wholly beyond a platen face (but the two end
  // rings) gets p L dz (to 1e-12, round-off of the band from the rows' mean heights), without a
  // vertical component; the rows on the sample (straddling ones included) and the volume are bitwise
  // unchanged.
  membrane::MembraneParams on = static_params();
  on.has_skirts = true;
  membrane::MembraneParams off = on;
  on.load_overhang = true;
  auto a = make_membrane_scene(off, false);
  auto b = make_membrane_scene(on, false);
  for (auto* s : {&a, &b}) {
    s->mem->set_pressure(1e6);
    s->mem->update();
  }
  const auto& ra = a.mem->rows();
  const auto& rb = b.mem->rows();
  const std::size_t K = ra.size();
  std::size_t beyond = 0;
  for (std::size_t k = 0; k < K; ++k) {
    if (k == 0 || k + 1 == K) {  // the clamped end rings: never loaded
      CHECK(rb[k].f_h == 0);
      continue;
    }
    CHECK(rb[k].f_z == ra[k].f_z);  // the vertical component only from the band on the sample
    if (ra[k].thickness > 0) {      // a row on the sample (straddling a face included): bitwise the same
      CHECK(rb[k].f_h == ra[k].f_h);
      continue;
    }
    const Real dz = 0.5 * (ra[k + 1].geom.z_mean - ra[k - 1].geom.z_mean);
    CHECK(rb[k].f_h == Approx(1e6 * ra[k].geom.perimeter * dz).epsilon(1e-12));
    if (ra[k].thickness <= 0) {
      CHECK(rb[k].f_z == 0);
      CHECK(ra[k].f_h == 0);
      ++beyond;
    }
  }
  CHECK(beyond > 10);  // the 10 % membrane length beyond each platen (D4)
  CHECK(b.mem->volume(AreaConvention::centre) == a.mem->volume(AreaConvention::centre));
  // without skirts it is refused
  membrane::MembraneParams bad = static_params();
  bad.load_overhang = true;
  CHECK_THROWS_WITH(make_membrane_scene(bad, false), Catch::Contains("load_overhang needs the platen skirts"));
}

TEST_CASE("end rings (D10): the top ring moves with the top platen, or stays fixed in space", "[unit][membrane]") {
  // The top platen moves down at v; after update() the top ring's balls have exactly the platen's
  // velocity (reference) or zero (top_ring_follows_platen = false); the bottom ring has the bottom
  // platen's (here 0) either way, and no ball moves sideways.
  const Real v = -0.05;
  for (bool follows : {true, false}) {
    membrane::MembraneParams mp = static_params();
    mp.top_ring_follows_platen = follows;
    auto s = make_membrane_scene(mp, false);
    const std::size_t top = s.sim->n_walls() > 1 ? 1 : 0;
    s.sim->set_wall_velocity(top, {0, 0, v});
    s.mem->update();
    const auto& ps = s.sim->particles();
    const std::size_t n = s.mem->grid().cols, last = s.mem->begin() + (s.mem->grid().rows - 1) * n;
    for (std::size_t j = 0; j < n; ++j) {
      CHECK(ps.vz[last + j] == (follows ? v : 0.0));
      CHECK(ps.vz[s.mem->begin() + j] == 0.0);
      CHECK(ps.vx[last + j] == 0.0);
      CHECK(ps.vy[s.mem->begin() + j] == 0.0);
    }
  }
}

TEST_CASE("a membrane of absurdly many balls is refused before it is allocated", "[unit][membrane]") {
  // issue 16 case 12: a tiny d_min made the constructor loop or allocate without end
  for (const Real d_min : {1e-7, 1e-9}) {
    INFO(d_min);
    SimParams p;
    p.check_timestep = false;
    Simulation sim(p);
    const std::size_t bot = sim.add_disc({0, 0, 0}, {0, 0, 1}, 0.023, 1e8, 1e8, 0.0, "bottom platen");
    const std::size_t top = sim.add_disc({0, 0, 0.1}, {0, 0, -1}, 0.023, 1e8, 1e8, 0.0, "top platen");
    core::BondStore bonds(sim);
    membrane::MembraneGeometry g;
    g.r_sample = 0.025, g.d_min = d_min, g.bottom_wall = bot, g.top_wall = top;
    CHECK_THROWS_AS(membrane::Membrane(sim, bonds, g, static_params()), core::InvalidInput);
    CHECK_THROWS_WITH(membrane::Membrane(sim, bonds, g, static_params()), Catch::Contains("balls"));
    CHECK(sim.particles().size() == 0);
  }
}

TEST_CASE("penetration measure: beyond the plane of the ball over whose patch the sphere lies, folds included",
          "[unit][membrane][monitor]") {
  // A patch of sleeve at radius R on the x axis (mm, in m): in-row neighbours w, e (counter-clockwise, +y,
  // 1.34 mm apart), the up and down neighbours' means u, d; the ball's patch half-size h is half the larger
  // of |e - w| and |u - d|. Exact arithmetic on these small multiples of 1e-3 up to rounding: 1e-15 m.
  using membrane::P3;
  const Real mm = 1e-3, R = 25 * mm, a = 0.67 * mm, tol = 1e-15;
  const P3 b{R, 0, 0}, w{R, -a, 0}, e{R, a, 0};
  const auto depth = [&](P3 s, P3 u, P3 d) { return membrane::sheet_depth(b, s, w, e, u, d); };
  const P3 up{R, 0, mm}, down{R, 0, -mm};  // h = 1 mm
  const Real untested = -std::numeric_limits<Real>::infinity();
  SECTION("a straight sleeve: the sphere's centre inside or outside by its radial distance") {
    CHECK_THAT(depth({R - 2 * mm, 0, 0}, up, down), Catch::Matchers::WithinAbs(-2 * mm, tol));
    CHECK_THAT(depth({R + 0.5 * mm, 0, 0.3 * mm}, up, down), Catch::Matchers::WithinAbs(0.5 * mm, tol));
  }
  SECTION("a sphere pushing out between the balls: over the ball's patch and beyond its plane") {
    CHECK_THAT(depth({R + 0.2 * mm, 0.3 * mm, 0.5 * mm}, up, down), Catch::Matchers::WithinAbs(0.2 * mm, tol));
    CHECK(depth({R + 0.2 * mm, 0, 1.01 * mm}, up, down) == untested);  // over the next row's patch
  }
  SECTION("a fold tilted past horizontal (fig7_p12, 12 MPa, 13.7 %): a sphere resting on it from above") {
    // rows step out 1 mm each while the row above sits 0.01 mm lower: the lattice normal faces down with
    // an outward part of -0.01; the sphere 1.85 mm above and 1.45 mm inward. Oriented away from the
    // row's centre, as before, the normal flipped and this read +1.84 mm; along the lattice normal it is
    // -1.84 mm, and the sphere lies 1.47 mm along the sheet from the ball (h = 1 mm): not judged here.
    const P3 u{R + mm, 0, -0.01 * mm}, d{R - mm, 0, 0.01 * mm};
    CHECK(depth({R - 1.45 * mm, 0, 1.85 * mm}, u, d) == untested);
  }
  SECTION("a fold tilted 45 degrees (fig7_p12, 13.6 %): the sphere 1.70 mm above and 1.55 mm inward") {
    // normal (1, 0, 1) / sqrt 2: the plane reads +0.106 mm, but the sphere lies 2.30 mm along the sheet
    // (h = 1.41 mm), over the rows above
    const P3 u{R - mm, 0, mm}, d{R + mm, 0, -mm};
    CHECK(depth({R - 1.55 * mm, 0, 1.7 * mm}, u, d) == untested);
  }
  SECTION("a wrinkle tilted 8 degrees (fig7_p8, 8 MPa, 14.0 %): a sphere 2.0 mm below, 0.18 mm inward") {
    // normal (cos 8, 0, -sin 8): the plane reads +0.10 mm; the sphere lies 2.0 mm along the sheet (h = 1.15 mm)
    const Real t = 8 * std::numbers::pi / 180, L = 1.15 * mm;
    const P3 u{R + L * std::sin(t), 0, L * std::cos(t)}, d{R - L * std::sin(t), 0, -L * std::cos(t)};
    CHECK(depth({R - 0.18 * mm, 0, -2 * mm}, u, d) == untested);
  }
  SECTION("the reversed layer of a sleeve folded over itself (fig7_p8, 14.3 %): not tested") {
    // the rows above the ball lie below those beneath it: the lattice normal points into the sample
    const P3 u{R + 0.2 * mm, 0, -0.5 * mm}, d{R - 0.2 * mm, 0, 0.5 * mm};
    CHECK(depth({R - 0.5 * mm, 0, 0}, u, d) == untested);
    CHECK(depth({R + 0.5 * mm, 0, 0}, up, down) > 0);  // the same sphere outside an ordered patch
  }
  SECTION("a healthy fold of a barrel (fig7_p8, 15 %): a sphere on it from above, slightly further out") {
    const P3 u{R + 1.3 * mm, 0, 0.3 * mm}, d{R - 1.3 * mm, 0, -0.3 * mm};  // the radial distance alone reads +0.12 mm
    CHECK(depth({R + 0.12 * mm, 0, 1.7 * mm}, u, d) < 0);
  }
}

TEST_CASE("penetration measure: the ring array's lattice normal points outward at every ball as generated",
          "[unit][membrane][monitor]") {
  auto s = make_membrane_scene(static_params(), false);
  const auto& m = *s.mem;
  const auto& ps = s.sim->particles();
  const auto& g = m.grid();
  const auto at = [&](std::size_t q) {
    return membrane::P3{ps.x[m.begin() + q], ps.y[m.begin() + q], ps.z[m.begin() + q]};
  };
  const auto mean = [&](std::size_t p, std::size_t q) {
    const auto a = at(p), b = at(q);
    return membrane::P3{0.5 * (a.x + b.x), 0.5 * (a.y + b.y), 0.5 * (a.z + b.z)};
  };
  std::size_t n_tested = 0;
  for (std::size_t row = 1; row + 1 < g.rows; ++row)
    for (std::size_t col = 0; col < g.cols; ++col) {
      std::size_t u0 = 0, u1 = 0, d0 = 0, d1 = 0;
      g.up_neighbours(row, col, u0, u1);
      g.down_neighbours(row, col, d0, d1);
      const auto c = static_cast<std::ptrdiff_t>(col);
      const auto b = at(g.index(row, c));
      const Real rho = std::sqrt(b.x * b.x + b.y * b.y);
      // a point 0.1 mm further out along the radius: outside by 0.1 mm (to rounding)
      const membrane::P3 out{b.x * (1 + 1e-4 / rho), b.y * (1 + 1e-4 / rho), b.z};
      const Real d =
          membrane::sheet_depth(b, out, at(g.index(row, c - 1)), at(g.index(row, c + 1)), mean(u0, u1), mean(d0, d1));
      CHECK(d == Approx(1e-4).epsilon(1e-9));
      ++n_tested;
    }
  CHECK(n_tested == 121 * 103);
}

TEST_CASE(
    "penetration, sample side: a sphere inside a fold's neighbouring row is inside the sleeve; outside all, it is not",
    "[unit][membrane][monitor]") {
  // One sample sphere at mid-height and a membrane around it; the row nearest the sphere in height is
  // pulled 1 mm inward at every azimuth (the reversed layer of a fold), its neighbours stay on the
  // cylinder. A sphere between the two radii is inside the sleeve (no event: the nearest row's polygon
  // alone said outside); one beyond the neighbours' radius is outside (an event naming it).
  for (const Real out_mm : {-0.4, 0.5}) {
    MembraneScene s;
    SimParams p;
    p.dt = 1e-7, p.skin = 2e-4, p.check_timestep = false;
    s.sim = std::make_unique<Simulation>(p);
    const std::size_t bot = s.sim->add_disc({0, 0, 0}, {0, 0, 1}, 0.023, 1e8, 1e8, 0.0, "bottom platen");
    const std::size_t top = s.sim->add_disc({0, 0, 0.1}, {0, 0, -1}, 0.023, 1e8, 1e8, 0.0, "top platen");
    core::ParticleSpec sp;
    sp.x = 0, sp.y = 0, sp.z = 0.05, sp.radius = 1e-3, sp.density = 2650, sp.k_n = sp.k_s = 1e7, sp.mu = 0.5;
    const std::vector<core::ParticleSpec> one{sp};
    s.sim->add_particles(one);
    s.bonds = std::make_unique<core::BondStore>(*s.sim);
    membrane::MembraneGeometry g;
    g.r_sample = 0.025, g.d_min = 0.002, g.bottom_wall = bot, g.top_wall = top;
    s.mem = std::make_unique<membrane::Membrane>(*s.sim, *s.bonds, g, static_params());
    const auto& rows = s.mem->rows();
    std::size_t near = 0;
    for (std::size_t r = 0; r < rows.size(); ++r)
      if (std::fabs(rows[r].geom.z_mean - 0.05) < std::fabs(rows[near].geom.z_mean - 0.05)) near = r;
    const Real rc = s.mem->centre_radius(), n = static_cast<Real>(s.mem->grid().cols);
    auto& ps = s.sim->particles();
    for (std::size_t c = 0; c < s.mem->grid().cols; ++c) {
      const std::size_t q = s.mem->begin() + near * s.mem->grid().cols + c;
      const Real th = std::atan2(ps.y[q], ps.x[q]);
      ps.x[q] = (rc - 1e-3) * std::cos(th), ps.y[q] = (rc - 1e-3) * std::sin(th);
    }
    // the sphere at the azimuth of a ball of the nearest row, between the pulled-in row (rc - 1 mm, its
    // polygon's edge a little further in) and the neighbours' polygons (edges at rc cos(pi / n))
    const std::size_t q0 = s.mem->begin() + near * s.mem->grid().cols;
    const Real th0 = std::atan2(ps.y[q0], ps.x[q0]), rho = rc * std::cos(std::numbers::pi / n) + out_mm * 1e-3;
    ps.x[0] = rho * std::cos(th0), ps.y[0] = rho * std::sin(th0), ps.z[0] = ps.z[q0];
    s.mem->update_geometry();
    std::size_t events = 0;
    for (const auto& e : s.mem->check_health())
      if (e.kind == membrane::MonitorEvent::penetration) {
        ++events;
        CHECK(e.particle_id == ps.id[0]);
      }
    INFO("sphere " << out_mm << " mm beyond the neighbours' polygon edge");
    CHECK(events == (out_mm > 0 ? 1u : 0u));
  }
}
