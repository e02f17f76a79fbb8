// The run's measures of the sample (scenarios/analysis.hpp, issue 15) against constructed answers: the
// solid fraction of a simple cubic lattice per slice, and the shear-band detector on a rotation field
// concentrated in a slab of known dip and position.
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include <random>
#include "analysis.hpp"
#include "support/scenes.hpp"

using namespace dem;

namespace {
/// Spheres of radius r on a simple cubic lattice of pitch a filling a cylinder (R, [0, H]).
std::unique_ptr<core::Simulation> lattice(Real a, Real r, Real R, Real H) {
  core::SimParams p;
  p.check_timestep = false;
  auto sim = std::make_unique<core::Simulation>(p);
  std::vector<core::ParticleSpec> specs;
  for (Real z = 0.5 * a; z < H; z += a)
    for (Real y = -R + 0.5 * a; y < R; y += a)
      for (Real x = -R + 0.5 * a; x < R; x += a) {
        if (x * x + y * y > R * R) continue;
        core::ParticleSpec s;
        s.x = x, s.y = y, s.z = z, s.radius = r, s.density = 2650, s.k_n = 1e7, s.k_s = 1e7;
        specs.push_back(s);
      }
  sim->add_particles(specs);
  return sim;
}
}  // namespace

TEST_CASE("sample_profile: the solid fraction of a simple cubic lattice in every slice", "[unit][analysis]") {
  // pitch a, radius 0.45 a: solid fraction (4/3 pi r^3) / a^3 = 0.3817; the slices span whole layers
  // (H = 20 a, 10 slices of 2 a), the area is the lattice's own (points per layer x a^2)
  const Real a = 0.003, r = 0.45 * a, R = 0.03, H = 20 * a;
  auto sim = lattice(a, r, R, H);
  const std::size_t per_layer = sim->particles().size() / 20;
  const auto prof = scenarios::sample_profile(*sim, nullptr, 0, 0.0, H, static_cast<Real>(per_layer) * a * a, 10);
  const Real expected = 4.0 / 3.0 * std::numbers::pi * r * r * r / (a * a * a);
  for (const auto& s : prof) {
    CHECK(s.solid_fraction == Approx(expected).epsilon(1e-9));  // exact sphere-slab volumes
    CHECK(s.n_spheres == 2 * per_layer);
  }
  const auto spread = scenarios::profile_spread(prof);
  CHECK(spread.max_solid_fraction_dev < 1e-9);
}

TEST_CASE("detect_band: a rotation field concentrated in a 60 deg slab through mid-height is found",
          "[unit][analysis]") {
  const Real a = 0.003, R = 0.025, H = 0.1;
  auto sim = lattice(a, 0.4 * a, R, H);
  const auto& ps = sim->particles();
  // the band: the plane through (0, 0, H/2) dipping 60 deg towards +x, 15 mm thick; w 1 in it, 0.1 out
  const Real dip = 60 * std::numbers::pi / 180, nx = std::sin(dip), nz = std::cos(dip);
  std::vector<double> w(ps.size());
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Real s = nx * ps.x[i] + nz * (ps.z[i] - 0.5 * H);
    w[i] = std::fabs(s) < 0.0075 ? 1.0 : 0.1;
  }
  const auto b = scenarios::detect_band(*sim, 0, w, 0.0, H, 0.015, 0.006, R - 0.006);
  INFO("dip " << b.dip_deg << " direction " << b.dip_direction_deg << " axis height " << b.z_axis << " contrast "
              << b.contrast);
  REQUIRE(b.found);
  CHECK(std::fabs(b.dip_deg - 60) <= 5);  // the 5 deg grid
  CHECK(std::fabs(b.z_axis - 0.5) < 0.05);
  // the ideal slab's contrast: 1 / the mean of w over the interior spheres the detector sees
  double sum = 0, n = 0;
  for (std::size_t i = 0; i < ps.size(); ++i)
    if (ps.z[i] >= 0.006 && ps.z[i] <= H - 0.006 && ps.x[i] * ps.x[i] + ps.y[i] * ps.y[i] <= (R - 0.006) * (R - 0.006))
      sum += w[i], n += 1;
  CHECK(b.contrast == Approx(n / sum).epsilon(0.1));  // the 5 deg grid and the lattice's discreteness
  // a uniform field has no band: contrast ~1
  std::vector<double> u(ps.size(), 1.0);
  CHECK(scenarios::detect_band(*sim, 0, u, 0.0, H, 0.015, 0.006, R - 0.006).contrast == Approx(1.0));
}

TEST_CASE("detect_band: rank weights find the inclined zone that a few fast rollers hide", "[unit][analysis]") {
  // The full-size 1 MPa run's picture (docs/membrane_fidelity.md): an inclined zone where many spheres
  // rotate 3x the background, and a thin vertical slab at the sleeve where a few roll 30x. By w itself
  // the slab wins; by rank (the fifth most rotated = 1) the zone does.
  const Real a = 0.003, R = 0.025, H = 0.1;
  auto sim = lattice(a, 0.4 * a, R, H);
  const auto& ps = sim->particles();
  const Real dip = 45 * std::numbers::pi / 180, nx = std::sin(dip), nz = std::cos(dip);
  std::vector<double> w(ps.size());
  std::size_t n_zone = 0, n_slab = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Real s = nx * ps.x[i] + nz * (ps.z[i] - 0.5 * H);
    const bool slab = ps.y[i] > 0.0135 && ps.y[i] < 0.0165;  // 1 layer of the lattice, 0.0135 < y < R - 0.006
    w[i] = slab ? 30.0 : std::fabs(s) < 0.0075 ? 3.0 : 1.0;
    n_slab += slab, n_zone += !slab && std::fabs(s) < 0.0075;
  }
  INFO("zone " << n_zone << " slab " << n_slab << " of " << ps.size());
  const auto raw = scenarios::detect_band(*sim, 0, w, 0.0, H, 0.015, 0.006, R - 0.006);
  const auto ranked = scenarios::detect_band(*sim, 0, w, 0.0, H, 0.015, 0.006, R - 0.006,
                                             {0.2, true, scenarios::BandScore::contrast, {}, false});
  INFO("raw: dip " << raw.dip_deg << " contrast " << raw.contrast << "; ranked: dip " << ranked.dip_deg << " direction "
                   << ranked.dip_direction_deg << " axis height " << ranked.z_axis << " contrast " << ranked.contrast
                   << " share " << ranked.share);
  REQUIRE(raw.found);
  REQUIRE(ranked.found);
  CHECK(raw.dip_deg >= 80);  // the vertical slab
  CHECK(std::fabs(ranked.dip_deg - 45) <= 5);
  CHECK(std::fabs(ranked.z_axis - 0.5) < 0.05);
  // the zone plus the slab make up more than a fifth, so the top fifth is the slab and the zone's
  // spheres: the ranked contrast is bounded by 1 / 0.2 = 5, and the zone's slab holds most of them
  CHECK(ranked.contrast <= 5.0 + 1e-12);
  CHECK(ranked.share > 0.5);
  CHECK(ranked.rotation_share > 0);
  CHECK(ranked.rotation_share < 1);
}

TEST_CASE(
    "detect_band: scored by significance over a thickness scan, a thin band's dip is found; by contrast a "
    "thicker slab leans flatter",
    "[unit][analysis]") {
  // Spheres at random in the reference cylinder (R 25 mm, H 100 mm; the detector leaves out 6 mm at
  // the platens and the sleeve), w exponential with mean 1, x6 inside a band of dip `dip` and thickness
  // `band` through mid-height; rank weights, through the axis, refined, as in summary.json. The matched
  // filter (significance, slabs of 2-8 x 3 mm) finds each band's dip and direction to a degree or two
  // and its thickness to a step of the scan; one 15 mm slab scored by contrast finds a 9 mm band too
  // flat (docs/membrane_fidelity.md: 5-15 deg for bands of 6-9 mm).
  const Real R = 0.025, H = 0.1;
  core::SimParams p;
  p.check_timestep = false;
  core::Simulation sim(p);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u01(0, 1);
  std::vector<core::ParticleSpec> specs;
  while (specs.size() < 7000) {
    core::ParticleSpec s;
    s.x = R * (2 * u01(rng) - 1), s.y = R * (2 * u01(rng) - 1), s.z = H * u01(rng);
    if (s.x * s.x + s.y * s.y > R * R) continue;
    s.radius = 1e-4, s.density = 2650, s.k_n = 1e7, s.k_s = 1e7;
    specs.push_back(s);
  }
  sim.add_particles(specs);
  const auto& ps = sim.particles();
  std::vector<double> noise(ps.size());
  for (auto& x : noise) x = -std::log(1 - u01(rng));
  const scenarios::BandOptions matched{0.2, true, scenarios::BandScore::significance, {2, 3, 4, 5, 6, 7, 8}, true};
  // (thickness, dip) off the 5 deg grid, so that the refinement is what finds them
  const std::pair<double, int> cases[] = {{0.006, 32}, {0.006, 58}, {0.009, 47}, {0.015, 32}, {0.015, 58}};
  for (const auto& [band, dip_deg] : cases) {
    const Real dip = dip_deg * std::numbers::pi / 180, nx = std::sin(dip), nz = std::cos(dip);
    std::vector<double> w(ps.size());
    for (std::size_t i = 0; i < ps.size(); ++i)
      w[i] = noise[i] * (std::fabs(nx * ps.x[i] + nz * (ps.z[i] - 0.5 * H)) < 0.5 * band ? 6.0 : 1.0);
    const auto b = scenarios::detect_band(sim, 0, w, 0.0, H, 0.003, 0.006, R - 0.006, matched);
    INFO("band " << band << " dip " << dip_deg << ": found dip " << b.dip_deg << " direction " << b.dip_direction_deg
                 << " thickness " << b.thickness << " axis " << b.z_axis << " significance " << b.significance);
    REQUIRE(b.found);
    CHECK(std::fabs(b.dip_deg - dip_deg) <= 2);  // the refinement's 1 deg steps and the field's noise
    CHECK(std::min(b.dip_direction_deg, 360 - b.dip_direction_deg) <= 4);
    CHECK(std::fabs(b.thickness - band) <= 0.0031);  // to a step of the scan
    CHECK(std::fabs(b.z_axis - 0.5) < 0.05);
    CHECK(b.significance > 10);
    if (band == 0.009) {  // one 15 mm slab scored by contrast: too flat
      const auto flat = scenarios::detect_band(sim, 0, w, 0.0, H, 0.015, 0.006, R - 0.006,
                                               {0.2, true, scenarios::BandScore::contrast, {}, false});
      INFO("contrast, 15 mm slab: dip " << flat.dip_deg);
      CHECK(flat.dip_deg <= dip_deg - 5);
    }
  }
  // no band: a field without structure scores low, and a uniform one finds nothing
  const auto none = scenarios::detect_band(sim, 0, noise, 0.0, H, 0.003, 0.006, R - 0.006, matched);
  CHECK(none.significance < 6);
  CHECK_FALSE(scenarios::detect_band(sim, 0, std::vector<double>(ps.size(), 1.0), 0.0, H, 0.003, 0.006, R - 0.006,
                                     {0, true, scenarios::BandScore::significance, {2, 4}, false})
                  .found);
}

TEST_CASE("bulge_measures: a barrel passes both indices, a cone only the end-mean one", "[unit][analysis]") {
  // 101 rows between the platens. A barrel r = 1 + 0.05 sin(pi z): the middle third's largest radius
  // 1.05 (z = 0.5), each end window's mean 1 + 0.05 x (mean of sin(pi z) over z in [0.05, 0.2]) = 1.0197
  // (by symmetry the same at both ends): both indices 1.05 / 1.0197 = 1.0297.
  // A cone r = 1.05 - 0.1 z (the lower half wide, the top narrow, as seed 2 fails at 12 MPa): the middle
  // third's largest radius 1.05 - 0.1 / 3 = 1.01667 (at z = 1/3); the end windows' means 1.0375 (z = 0.125)
  // and 0.9625 (z = 0.875), their mean 1.0: index 1.0167 > 1, barrel_index 1.01667 / 1.0375 = 0.980 < 1.
  auto rows = [](auto radius) {
    scenarios::BulgeProfile b;
    for (int k = 0; k <= 100; ++k) b.z_rel.push_back(k / 100.0), b.radius.push_back(radius(k / 100.0));
    scenarios::bulge_measures(b);
    return b;
  };
  const scenarios::BulgeProfile barrel = rows([](double z) { return 1 + 0.05 * std::sin(std::numbers::pi * z); });
  double s = 0;  // the end window's mean of sin(pi z) over the rows z = 0.05, 0.06, ..., 0.20
  for (int k = 5; k <= 20; ++k) s += std::sin(std::numbers::pi * k / 100.0) / 16;
  CHECK_THAT(barrel.index, Catch::Matchers::WithinRel(1.05 / (1 + 0.05 * s), 1e-12));
  CHECK_THAT(barrel.barrel_index, Catch::Matchers::WithinRel(barrel.index, 1e-12));
  CHECK(barrel.barrel_index > 1.02);
  const scenarios::BulgeProfile cone = rows([](double z) { return 1.05 - 0.1 * z; });
  CHECK_THAT(cone.index, Catch::Matchers::WithinRel((1.05 - 0.1 * 0.34) / 1.0, 1e-12));  // row z = 0.34
  CHECK_THAT(cone.barrel_index, Catch::Matchers::WithinRel((1.05 - 0.1 * 0.34) / 1.0375, 1e-12));
  CHECK(cone.index > 1.01);
  CHECK(cone.barrel_index < 0.99);
  // the tenths are over the end mean: the cone's bottom tenth (rows 0-0.09) 1.0455
  CHECK_THAT(cone.tenths[0], Catch::Matchers::WithinRel(1.05 - 0.1 * 0.045, 1e-12));
}
