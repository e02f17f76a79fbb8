// docs/model.md §4.10 and §6 case 12: measurement spheres on regular packings (porosity, coordination,
// stress in the PFC 3.1 and Love-Weber forms), the eigenvalue solver, and the sign conventions of
// pair, wall and bond forces checked through closed forms.
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include "dem/core/bond_store.hpp"
#include "dem/core/measure.hpp"
#include "support/lattice_scenes.hpp"

using namespace dem;
using namespace dem::core;
using namespace dem::test;

namespace {
constexpr Real kPi = std::numbers::pi;
constexpr Real kR = 1e-3, kD = 2 * kR;  // ball radius and diameter [m]
constexpr Real kKn = 1e7;               // ball kn; equal balls: series K_n = kn / 2
// Exactly touching lattices: at spacing d the rounding of |x_j - x_i| decides whether U_n = 0 or
// -1 ulp (the FCC lattice at spacing exactly d has *no* active contact in this engine, the simple
// cubic one all of them). A spacing d (1 - 1e-9) makes every neighbour pair touch by 2e-12 m
// (porosity change ~1e-17, negligible), the intended "zero overlap" state.
constexpr Real kTouch = kD * (1 - 1e-9);

// Sphere centres deliberately off the lattice (a centre or radius on a lattice shell puts balls
// exactly on the boundary): a fixed quasi-random sequence in the unit cell.
std::array<Real, 3> offset(int k) {
  return {std::fmod(0.37 * k, 1.0) * kD, std::fmod(0.61 * k + 0.1, 1.0) * kD, std::fmod(0.83 * k + 0.2, 1.0) * kD};
}
}  // namespace

TEST_CASE("measure: porosity and coordination of simple cubic and FCC packings (case 12)", "[measure]") {
  struct Case {
    Lattice kind;
    Real n_exact;
    Real z_exact;
  };
  const Case cases[] = {{Lattice::simple_cubic, 1 - kPi / 6, 6}, {Lattice::fcc, 1 - kPi / (3 * std::sqrt(2.0)), 12}};
  for (const auto& c : cases) {
    // The lattice reaches 4 d beyond the largest sphere: every ball with centre inside has its full
    // shell of neighbours, every ball cut by the boundary exists.
    Simulation sim = lattice_simulation(c.kind, kR, kTouch, 10 * kD, kKn);
    for (Real radius : {5 * kD, 6 * kD}) {
      for (int k = 0; k < 8; ++k) {
        const MeasureResult m = measure(sim, nullptr, {offset(k), radius});
        CAPTURE(static_cast<int>(c.kind), radius / kD, k, m.porosity, c.n_exact);
        // docs/model.md §6 case 12: 1 %. Measured max 0.67 % (SC) and 0.22 % (FCC) at 5 d: the solid
        // fraction of a finite sphere fluctuates with its position on the lattice (exact lenses leave
        // no other error); at 3 d it reaches 2 % (SC), hence the >= 5 d rule.
        CHECK(std::fabs(m.porosity / c.n_exact - 1) < 0.01);
        // Every ball inside has exactly its lattice neighbours: exact counts.
        CHECK(m.coordination == c.z_exact);
        CHECK(m.coordination_mechanical == c.z_exact);
        CHECK(m.n_balls > 400);
      }
    }
  }
}

TEST_CASE("measure: simple cubic stress under uniform overlap, PFC and Love-Weber forms (case 12)", "[measure]") {
  // Spacing a = d - delta: every contact carries F = K_n delta along a lattice axis, one contact per ball
  // per axis, so sigma_ii = K_n delta a / a^3 = K_n delta / a^2 (compression positive), no shear.
  const Real delta = 1e-6, a = kD - delta, k_series = kKn / 2;
  const Real sigma = k_series * delta / (a * a);
  Simulation sim = lattice_simulation(Lattice::simple_cubic, kR, a, 15 * kD, kKn);
  const Real radii[] = {3 * kD, 5 * kD, 8 * kD, 12 * kD};
  Real rms_pfc[4] = {}, rms_love[4] = {};
  constexpr int kCentres = 16;
  for (int q = 0; q < 4; ++q) {
    Real max_pfc = 0, max_love = 0;
    for (int k = 0; k < kCentres; ++k) {
      const MeasureResult m = measure(sim, nullptr, {offset(k), radii[q]});
      for (int i = 0; i < 3; ++i) {
        const Real e_p = m.stress_pfc[4 * i] / sigma - 1, e_l = m.stress_love[4 * i] / sigma - 1;
        rms_pfc[q] += e_p * e_p, rms_love[q] += e_l * e_l;
        max_pfc = std::max(max_pfc, std::fabs(e_p)), max_love = std::max(max_love, std::fabs(e_l));
        for (int j = 0; j < 3; ++j) {
          if (i == j) continue;
          // Forces are exactly axis-aligned (no velocity, no shear): off-diagonals are exact zeros.
          CHECK(std::fabs(m.stress_pfc[3 * i + j]) <= 1e-12 * sigma);
          CHECK(std::fabs(m.stress_love[3 * i + j]) <= 1e-12 * sigma);
        }
        // Principal values of an isotropic diagonal tensor: the diagonal itself.
        CHECK(std::fabs(m.principal[i] - m.stress_pfc[4 * i]) <= 1e-12 * sigma);
      }
    }
    rms_pfc[q] = std::sqrt(rms_pfc[q] / (3 * kCentres)), rms_love[q] = std::sqrt(rms_love[q] / (3 * kCentres));
    CAPTURE(radii[q] / kD, max_pfc, max_love, rms_pfc[q], rms_love[q]);
    if (radii[q] >= 5 * kD) {
      // PFC form: its only error is the porosity's (sigma_pfc = (1 - n) a F / V_ball for this lattice),
      // the solid-fraction fluctuation of a finite sphere: measured max 0.61 % at 5 d. Tolerance 1.5 %.
      CHECK(max_pfc < 0.015);
      // Love-Weber form: the count of contact points inside a sphere fluctuates with its position
      // (a lattice-point discrepancy, a surface effect): measured max 2.2 % at 5 d. Tolerance 4 %
      // (docs/model.md: "agree to within a few % for >= 5 d").
      CHECK(max_love < 0.04);
    }
  }
  // Both boundary errors shrink as the sphere grows (measured rms PFC 0.79, 0.29, 0.11, 0.048 %;
  // Love 2.6, 1.0, 0.37, 0.19 % at 3, 5, 8, 12 d).
  for (int q = 0; q + 1 < 4; ++q) {
    CHECK(rms_pfc[q + 1] < rms_pfc[q]);
    CHECK(rms_love[q + 1] < rms_love[q]);
  }
  CHECK(rms_pfc[3] < 0.002);
  CHECK(rms_love[3] < 0.005);
}

TEST_CASE("measure: anisotropic simple cubic stress and principal ordering", "[measure]") {
  // Spacings a_x = a_y = d - delta, a_z = d - 2 delta: sigma_xx = sigma_yy = K delta / (a_y a_z),
  // sigma_zz = K 2 delta / (a_x a_y); sigma_1 = sigma_zz.
  const Real delta = 1e-6, ax = kD - delta, az = kD - 2 * delta, k_series = kKn / 2;
  SimParams p = exact_params(1e-8);
  p.skin = 0.05 * kR;
  Simulation sim(p);
  std::vector<ParticleSpec> v;
  for (int i = -11; i <= 11; ++i)
    for (int j = -11; j <= 11; ++j)
      for (int l = -11; l <= 11; ++l) {
        auto s = sphere(i * ax, j * ax, l * az, kR, kKn, kKn);
        s.flags = kFixedTranslation | kFixedRotation;
        v.push_back(s);
      }
  sim.add_particles(v);
  sim.step();
  const Real s_xx = k_series * delta / (ax * az), s_zz = k_series * 2 * delta / (ax * ax);
  const MeasureResult m = measure(sim, nullptr, {offset(3), 8 * kD});
  CAPTURE(m.stress_pfc[0], m.stress_pfc[4], m.stress_pfc[8], m.stress_love[0], m.stress_love[8], s_xx, s_zz);
  // Tolerances as in the isotropic case at 8 d (measured there: max 0.21 % PFC, 1.2 % Love).
  CHECK(std::fabs(m.stress_pfc[0] / s_xx - 1) < 0.01);
  CHECK(std::fabs(m.stress_pfc[4] / s_xx - 1) < 0.01);
  CHECK(std::fabs(m.stress_pfc[8] / s_zz - 1) < 0.01);
  CHECK(std::fabs(m.stress_love[0] / s_xx - 1) < 0.03);
  CHECK(std::fabs(m.stress_love[8] / s_zz - 1) < 0.03);
  CHECK(m.principal[0] == m.stress_pfc[8]);  // diagonal input: Jacobi does nothing, only sorts
  CHECK(m.principal[0] > m.principal[1]);
  CHECK(m.principal[1] >= m.principal[2]);
}

TEST_CASE("measure: symmetric eigenvalues of rotated diagonal tensors", "[measure]") {
  // R = Rz(0.7) Ry(-1.1) Rx(0.3); M = R diag(l) R^T must give back l (descending) to 1e-12 relative
  // (Jacobi is backward stable: errors ~ a few ulp of the largest |l|).
  auto rot = [](Real ax, Real ay, Real az) {
    const Real cx = std::cos(ax), sx = std::sin(ax), cy = std::cos(ay), sy = std::sin(ay), cz = std::cos(az),
               sz = std::sin(az);
    const Real rx[9] = {1, 0, 0, 0, cx, -sx, 0, sx, cx}, ry[9] = {cy, 0, sy, 0, 1, 0, -sy, 0, cy},
               rz[9] = {cz, -sz, 0, sz, cz, 0, 0, 0, 1};
    auto mul = [](const Real* a, const Real* b, Real* c) {
      for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
          c[3 * i + j] = 0;
          for (int k = 0; k < 3; ++k) c[3 * i + j] += a[3 * i + k] * b[3 * k + j];
        }
    };
    Real t[9], r[9];
    mul(rz, ry, t);
    mul(t, rx, r);
    std::array<Real, 9> out{};
    for (int i = 0; i < 9; ++i) out[i] = r[i];
    return out;
  };
  const std::array<Real, 9> r = rot(0.3, -1.1, 0.7);
  const std::array<Real, 3> sets[] = {{3e6, 1.5e6, -0.5e6}, {2.0, 2.0, -1.0}, {1.0, 1.0, 1.0}, {-4.0, 7.0, 1e-9}};
  for (const auto& l : sets) {
    std::array<Real, 9> m{};
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        for (int k = 0; k < 3; ++k) m[3 * i + j] += r[3 * i + k] * l[k] * r[3 * j + k];
    std::array<Real, 3> want = l;
    std::sort(want.begin(), want.end(), [](Real x, Real y) { return x > y; });
    const std::array<Real, 3> got = symmetric_eigenvalues(m);
    const Real scale = std::max({std::fabs(l[0]), std::fabs(l[1]), std::fabs(l[2])});
    for (int i = 0; i < 3; ++i) {
      CAPTURE(i, got[i], want[i]);
      CHECK(std::fabs(got[i] - want[i]) <= 1e-12 * scale);
    }
  }
  CHECK(symmetric_eigenvalues(std::array<Real, 9>{}) == std::array<Real, 3>{0, 0, 0});
}

TEST_CASE("measure: lens volumes", "[measure]") {
  // Equal spheres: V = pi (4r + d)(2r - d)^2 / 12; at d = r: 5 pi r^3 / 12. Containment and disjoint.
  const Real r = 1.3;
  for (Real d : {0.1, 0.5, 1.3, 2.0, 2.59}) {
    const Real want = kPi * (4 * r + d) * (2 * r - d) * (2 * r - d) / 12;
    CHECK(std::fabs(sphere_intersection_volume(r, r, d) - want) <= 1e-13 * want);
  }
  CHECK(sphere_intersection_volume(2.0, 0.5, 1.0) == Approx(4.0 / 3.0 * kPi * 0.125).epsilon(1e-15));
  CHECK(sphere_intersection_volume(2.0, 0.5, 2.5) == 0);
  // Continuity at the containment boundary (d = R - r): the lens tends to the small sphere.
  CHECK(sphere_intersection_volume(2.0, 0.5, 1.5 + 1e-9) == Approx(4.0 / 3.0 * kPi * 0.125).epsilon(1e-7));
  CHECK_THROWS_AS(measure(Simulation{}, nullptr, {{0, 0, 0}, 0.0}), InvalidInput);
}

TEST_CASE("measure: sign conventions of pair, wall and bond forces (closed forms)", "[measure][bonds]") {
  // Four separated sub-scenes of fixed balls, each with a closed-form force; a sphere of radius 50 mm
  // holds all of them, so sigma_love = (1/V) sum f (x) l, compression positive:
  //  (1) pair along x, overlap 1e-6: compressive, +K u (2r - u) / V in xx;
  //  (2) contact bond along y, gap 1e-6: tensile, -K g (2r + g) / V in yy;
  //  (3) ball on a floor plane (normal +z), overlap 2e-6: +K_w u (r - u/2) / V in zz;
  //  (4) parallel bond along x, ball B pulled at v for n steps: F̄_n = -k̄ A v dt n (tension) in xx.
  SimParams p = exact_params(1e-8);
  p.skin = 1e-4;
  Simulation sim(p);
  const Real u1 = 1e-6, g2 = 1e-6, u3 = 2e-6;
  auto fixed = [](ParticleSpec s) {
    s.flags = kFixedTranslation | kFixedRotation;
    return s;
  };
  std::vector<ParticleSpec> v{fixed(sphere(0, 0, 0.01, kR, kKn, kKn)),
                              fixed(sphere(kD - u1, 0, 0.01, kR, kKn, kKn)),  // (1) ids 0, 1
                              fixed(sphere(0, 0.01, 0.01, kR, kKn, kKn)),
                              fixed(sphere(0, 0.01 + kD + g2, 0.01, kR, kKn, kKn)),  // (2) 2, 3
                              fixed(sphere(0.01, 0.01, kR - u3, kR, kKn, kKn)),      // (3) 4
                              fixed(sphere(-0.01, 0, 0.01, kR, kKn, kKn)),
                              fixed(sphere(-0.01 + kD, 0, 0.01, kR, kKn, kKn))};  // (4) 5, 6
  sim.add_particles(v);
  sim.add_plane({0, 0, 0}, {0, 0, 1}, kKn, kKn, 0.5, "floor");
  BondStore bonds(sim);
  bonds.add_contact_bond(2, 3);
  ParallelBondParams pb;
  pb.r_bar = 0.5 * kR;
  const Real area = kPi * pb.r_bar * pb.r_bar;
  pb.k_n_bar = pb.k_s_bar = kKn / area;  // k̄ A = 1e7 N/m
  bonds.add_parallel_bond(5, 6, pb);
  const Real vb = 1e-3;
  auto& ps = sim.particles();
  ps.vx[ps.index_of(6)] = vb;  // prescribed (fixed translation keeps it)
  const int n_steps = 50;
  sim.run(n_steps);
  const Real k_series = kKn / 2;
  const MeasureSphere big{{0, 0, 0}, 0.05};
  const Real vol = 4.0 / 3.0 * kPi * 0.05 * 0.05 * 0.05;
  const MeasureResult m = measure(sim, &bonds, big);
  // Bond (4): force of the last step's evaluation (positions after n - 1 moves).
  const Real fn_bar = bonds.fn_bar[1];
  const Real d4 = kD + vb * p.dt * (n_steps - 1);
  CHECK(fn_bar == Approx(-kKn * vb * p.dt * n_steps).epsilon(1e-9));
  const Real want_xx = (k_series * u1 * (kD - u1) + fn_bar * d4) / vol;
  const Real want_yy = -k_series * g2 * (kD + g2) / vol;
  const Real want_zz = k_series * u3 * (kR - 0.5 * u3) / vol;
  CAPTURE(m.stress_love[0], want_xx, m.stress_love[4], want_yy, m.stress_love[8], want_zz);
  // Closed forms of single contacts: rounding only (1e-9 covers the 1e-6 differences of 2e-3 lengths).
  CHECK(m.stress_love[0] == Approx(want_xx).epsilon(1e-9));
  CHECK(m.stress_love[4] == Approx(want_yy).epsilon(1e-9));
  CHECK(m.stress_love[8] == Approx(want_zz).epsilon(1e-9));
  CHECK(m.stress_love[4] < 0);  // tension is negative
  // Closure: with every ball and contact inside, the PFC raw sum is exactly minus the Love sum, so
  // sigma_pfc = sigma_love V_mat / sum V_p, V_mat = sum V_p - overlap lenses (here (1) only).
  const Real vp = 7 * 4.0 / 3.0 * kPi * kR * kR * kR;
  const Real v_mat = vp - sphere_intersection_volume(kR, kR, kD - u1);
  CHECK(m.porosity == Approx(1 - v_mat / vol).epsilon(1e-12));
  for (int i = 0; i < 9; ++i) {
    CAPTURE(i);
    CHECK(m.stress_pfc[i] == Approx(m.stress_love[i] * v_mat / vp).epsilon(1e-9).margin(1e-12 * std::fabs(want_xx)));
  }
  // Contacts: pair (1), contact bond (2), wall (3), parallel bond (4) (its pair list contact has opened).
  CHECK(m.n_balls == 7);
  CHECK(m.n_contacts == 4);
  CHECK(m.coordination == Approx(7.0 / 7.0));
}

TEST_CASE("measure: membrane partners, rattlers, and a bonded touching pair counted once", "[measure][bonds]") {
  // Sample ball S0 at the origin touching S1 (+x), S2 (+y) and a membrane ball M (group 1, -x); S0-S2
  // also carries a parallel bond. Coordination over S0, S1, S2 = (3 + 1 + 1) / 3; mechanical: S1 and
  // S2 are rattlers (1 contact), S0 keeps S1 and S2 (M excluded): 2.
  SimParams p = exact_params(1e-8);
  Simulation sim(p);
  const Real u = 1e-6;
  auto fixed = [](ParticleSpec s, std::uint8_t g = 0) {
    s.flags = kFixedTranslation | kFixedRotation;
    s.group = g;
    return s;
  };
  std::vector<ParticleSpec> v{fixed(sphere(0, 0, 0, kR)), fixed(sphere(kD - u, 0, 0, kR)),
                              fixed(sphere(0, kD - u, 0, kR)), fixed(sphere(-(kD - u), 0, 0, kR), 1)};
  sim.add_particles(v);
  BondStore bonds(sim);
  ParallelBondParams pb;
  pb.r_bar = 0.5 * kR;
  pb.k_n_bar = pb.k_s_bar = 1e13;
  bonds.add_parallel_bond(0, 2, pb);
  sim.step();
  const MeasureResult m = measure(sim, &bonds, {{0, 0, 0}, 0.02});
  CHECK(m.n_balls == 3);
  CHECK(m.coordination == Approx(5.0 / 3.0));
  CHECK(m.coordination_mechanical == Approx(2.0));
  CHECK(m.n_contacts == 3);  // S0-S1, S0-S2 (pair + bond: one contact), S0-M
  // Love xx: the contacts S0-S1 and S0-M (both have a sample body), f (2r - u) each.
  const Real vol = 4.0 / 3.0 * kPi * 0.02 * 0.02 * 0.02;
  const Real f = kKn / 2 * u;
  const Real love_xx = 2 * f * (kD - u) / vol;
  CHECK(m.stress_love[0] == Approx(love_xx).epsilon(1e-9));
  // PFC xx: S0 gets f (r - u/2) from each of S1 and M, S1 gets f (r - u/2): 3 f (r - u/2) (membrane M
  // is not summed), times (1 - n) / sum V_p.
  const Real vp = 3 * 4.0 / 3.0 * kPi * kR * kR * kR;
  const Real lens = sphere_intersection_volume(kR, kR, kD - u);
  const Real v_mat = vp - 2 * lens;  // S0-S1, S0-S2; S0-M: M is not sample material
  CHECK(m.porosity == Approx(1 - v_mat / vol).epsilon(1e-12));
  CHECK(m.stress_pfc[0] == Approx(3 * f * (kR - 0.5 * u) * (v_mat / vol) / vp).epsilon(1e-9));
  // A sphere around S1 alone: S1 is inside, S0 is not; its contact point is outside (x = r - u/2).
  const MeasureResult m1 = measure(sim, &bonds, {{kD - u, 0, 0}, 0.9 * kR});
  CHECK(m1.n_balls == 1);
  CHECK(m1.coordination == 1.0);
  CHECK(m1.coordination_mechanical == 0.0);  // a rattler only
  CHECK(m1.n_contacts == 0);
  CHECK(m1.stress_love[0] == 0.0);
}

TEST_CASE("slab_stress: simple cubic layers under uniform overlap, closed form", "[measure]") {
  // One lattice layer per slab (slab faces halfway between layers), the layers that have both axial
  // neighbours. Every z contact carries K_n delta with arm a/2 on each ball: sigma_zz = K_n delta / a^2
  // over the slab volume (2m+1)^2 a^2 x a. In x and y the lattice's side faces have no outer
  // neighbour, so each row of 2m + 1 balls holds 2m contacts: sigma_xx = sigma_yy = 2m/(2m+1) K_n delta / a^2.
  // Closed forms, so the tolerance is rounding (1e-12 relative); forces are axis-aligned, so shear is 0.
  const Real delta = 1e-6, a = kD - delta, k_series = kKn / 2, half = 6 * kD;
  const Real sigma = k_series * delta / (a * a);
  Simulation sim = lattice_simulation(Lattice::simple_cubic, kR, a, half, kKn);
  const int m = static_cast<int>(std::floor(half / a));
  const std::size_t n_slabs = static_cast<std::size_t>(2 * m - 1);
  const Real side = (2 * m + 1) * a;
  const auto slabs =
      slab_stress(sim, nullptr, 0, (-m + 0.5) * a, (m - 0.5) * a, std::vector<Real>(n_slabs, side * side * a));
  REQUIRE(slabs.size() == n_slabs);
  const Real lateral = Real(2 * m) / Real(2 * m + 1);
  for (const auto& s : slabs) {
    CAPTURE(s.z_lo, s.stress[0] / sigma, s.stress[4] / sigma, s.stress[8] / sigma);
    CHECK(s.n_balls == static_cast<std::size_t>((2 * m + 1) * (2 * m + 1)));
    CHECK(std::fabs(s.stress[8] / sigma - 1) < 1e-12);
    CHECK(std::fabs(s.stress[0] / (lateral * sigma) - 1) < 1e-12);
    CHECK(std::fabs(s.stress[4] / (lateral * sigma) - 1) < 1e-12);
    for (int i : {1, 2, 3, 5, 6, 7}) CHECK(std::fabs(s.stress[i]) <= 1e-12 * sigma);
    CHECK(std::fabs(s.principal[0] / sigma - 1) < 1e-12);
    CHECK(std::fabs(s.principal[2] / (lateral * sigma) - 1) < 1e-12);
  }
  // Bad input: a clear error, no crash.
  CHECK_THROWS_AS(slab_stress(sim, nullptr, 0, 1, 0, {1.0}), InvalidInput);
  CHECK_THROWS_AS(slab_stress(sim, nullptr, 0, 0, 1, {}), InvalidInput);
  CHECK_THROWS_AS(slab_stress(sim, nullptr, 0, 0, 1, {1.0, 0.0}), InvalidInput);
}
