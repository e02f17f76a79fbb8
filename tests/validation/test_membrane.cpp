// docs/model.md §6 cases 15 and 17: the membrane around a rigid core under pressure (transmitted radial
// stress, no vertical drift), hoop-tension relief under inflation, and thread invariance.
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include <tbb/global_control.h>
#include "support/membrane_scenes.hpp"

using namespace dem;
using namespace dem::test;
using membrane::AreaConvention;

namespace {
// Sum of the radial (outward) force exerted by the core on the membrane balls [N].
Real core_radial_force(const MembraneScene& s) {
  const auto& wl = s.sim->wall_contacts();
  const auto& ps = s.sim->particles();
  Real f = 0;
  for (std::size_t c = 0; c < wl.size(); ++c) {
    if (wl.w[c] != s.core_wall || wl.overlap[c] < 0) continue;
    const Index i = wl.p[c];
    const Real rho = std::hypot(ps.x[i], ps.y[i]);
    f += (wl.f_x[c] * ps.x[i] + wl.f_y[c] * ps.y[i]) / rho;
  }
  return f;
}

MembraneScene settled_on_core(AreaConvention conv, Real p, bool relief, int steps, Real r0 = 0.025, Real h = 0.1) {
  membrane::MembraneParams mp = membrane::legacy_defaults();  // the engine defaults these tests were written on
  mp.area_convention = conv;
  mp.hoop_relief = relief;
  mp.has_skirts = false;  // the rigid core stands in for the sample and the skirts
  auto s = make_membrane_scene(mp, true, 1e-7, r0, h);
  s.sim->step();
  core::SimParams q = s.sim->params();
  q.dt = 0.8 * s.sim->critical_timestep();
  q.local_damping = 0.7;
  s.sim->set_params(q);
  s.mem->set_pressure(p);
  s.sim->run(static_cast<std::uint64_t>(steps));
  return s;
}
}  // namespace

TEST_CASE("case 15: membrane on a rigid core transmits p Rc/R0 (centre) or p (inner); no vertical drift",
          "[validation][membrane]") {
  const Real p = 1e6, r0 = 0.025, h = 0.1;
  for (auto conv : {AreaConvention::centre, AreaConvention::inner}) {
    auto s = settled_on_core(conv, p, true, 3000);
    const Real sigma_r = core_radial_force(s) / (2 * std::numbers::pi * r0 * h);
    const Real expected = conv == AreaConvention::centre ? p * s.mem->centre_radius() / r0 : p;
    INFO("convention " << (conv == AreaConvention::centre ? "centre" : "inner") << ": sigma_r = " << sigma_r);
    CHECK(sigma_r == Approx(expected).epsilon(0.005));  // 0.5 % (docs/model.md §6 case 15)
    // No vertical drift: each row stays within 1 % of the row spacing of where it was made. The
    // bound is ~4x the elastic scale f_h / K_bond (1.5 N / 5e5 N/m = 3 um) of the lattice's
    // Poisson-type response to hoop compression; sliding would be O(dz).
    const auto& rows = s.mem->rows();
    const Real dz0 = (rows.back().geom.z_mean - rows.front().geom.z_mean) / static_cast<Real>(rows.size() - 1);
    Real max_drift = 0;
    for (std::size_t k = 0; k < rows.size(); ++k)
      max_drift =
          std::max(max_drift, std::fabs(rows[k].geom.z_mean - (rows.front().geom.z_mean + static_cast<Real>(k) * dz0)));
    INFO("max row drift " << max_drift << " m, row spacing " << dz0 << " m");
    CHECK(max_drift < 0.01 * dz0);
    CHECK(s.mem->check_health().empty());
  }
}

TEST_CASE("case 17: hoop relief under 5 % inflation; without relief hoop tension obeys Laplace",
          "[validation][membrane]") {
  // A smaller membrane (R0 = 10 mm, H = 40 mm: 51 x 43 balls) keeps this test fast; nothing here
  // depends on the size.
  const Real p = 1e5, r0 = 0.010, h = 0.04;
  for (bool relief : {true, false}) {
    auto s = settled_on_core(AreaConvention::centre, p, relief, 1500, r0, h);
    s.mem->ring_bonds().keep_overlap = true;  // per-bond forces for the hoop tension below
    // Gap monitored on the rows of the central 80 % of the height. The rows within 10 % of H of a
    // platen sit where this test's rigid core ends abruptly next to the clamped O-ring: they stretch
    // conically, faster than one event per 100 steps can follow; they get a runaway bound only.
    Real max_gap_ratio = 0, max_gap_edge = 0;
    const int n_inc = 400;
    for (int g = 1; g <= n_inc; ++g) {  // 5 % in 400 increments of 20 steps: slow, quasi-static
      s.sim->set_wall_radius(s.core_wall, r0 * (1 + 0.05 * g / n_inc));
      s.sim->run(20);
      for (std::size_t k = 1; k + 1 < s.mem->rows().size(); ++k) {
        const auto& row = s.mem->rows()[k];
        if (row.thickness <= 0) continue;
        const Real ratio = row.geom.mean_gap / row.geom.r_mean;
        const bool central = row.geom.z_mean > 0.1 * h && row.geom.z_mean < 0.9 * h;
        (central ? max_gap_ratio : max_gap_edge) = std::max(central ? max_gap_ratio : max_gap_edge, ratio);
      }
    }
    s.sim->run(1500);
    const auto& rows = s.mem->rows();
    const auto& mid = rows[rows.size() / 2];
    if (relief) {
      INFO("max mean gap / r = " << max_gap_ratio << " (rows next to the platens " << max_gap_edge
                                 << "), growth events " << mid.n_growth);
      // The rule fires when the gap exceeds 1 %, so the gap can pass the threshold by what it grows in
      // the one step before the event (here 2e-5 r); 1.01 % bounds that and nothing more.
      CHECK(max_gap_ratio < 0.0101);
      CHECK(max_gap_edge < 0.03);  // no runaway next to the platens either
      const Real growth = mid.geom.r_mean / s.mem->ball_radius0() - 1;
      CHECK(growth == Approx(0.05).margin(0.0101));  // radii track the circumference: ~5 %
      CHECK(mid.n_growth >= 8);                      // in 0.5 % steps: about 10 events
      CHECK(mid.n_growth <= 12);
    } else {
      // Laplace for a ring, per unit height: core reaction = p * 2 pi R_m + 2 pi T, with R_m the
      // membrane centre-line radius and T the hoop tension (all bonds crossing a meridian cut).
      const auto& bonds = s.mem->ring_bonds();
      const auto& ps = s.sim->particles();
      const Real z0 = 0.25 * h, z1 = 0.75 * h;  // central half, away from the platens
      Real hoop = 0;
      for (std::size_t ball = 0; ball < bonds.n_balls(); ++ball)
        for (std::size_t slot = 0; slot < bonds.kSlots; ++slot) {
          if (!bonds.has_slot(ball, slot)) continue;
          const std::size_t i = bonds.begin() + ball, j = bonds.begin() + bonds.partner(ball, slot);
          if (ps.x[i] <= 0 || ps.x[j] <= 0 || (ps.y[i] > 0) == (ps.y[j] > 0)) continue;
          const Real zc = 0.5 * (ps.z[i] + ps.z[j]);
          if (zc < z0 || zc > z1) continue;
          hoop += std::fabs(bonds.force(ball, slot).y);
        }
      const Real tension = hoop / (z1 - z0);
      Real f_core = 0;
      const auto& wl = s.sim->wall_contacts();
      for (std::size_t c = 0; c < wl.size(); ++c) {
        const Index i = wl.p[c];
        if (wl.w[c] != s.core_wall || wl.overlap[c] < 0 || ps.z[i] < z0 || ps.z[i] > z1) continue;
        f_core += (wl.f_x[c] * ps.x[i] + wl.f_y[c] * ps.y[i]) / std::hypot(ps.x[i], ps.y[i]);
      }
      const Real r_m = mid.geom.perimeter / (2 * std::numbers::pi);
      const Real per_height = f_core / (z1 - z0);
      INFO("core reaction per height " << per_height << " N/m, p 2pi R_m " << p * 2 * std::numbers::pi * r_m
                                       << ", 2 pi T " << 2 * std::numbers::pi * tension);
      CHECK(tension > 10 * p * r_m);  // hoop tension has built up and dominates
      // 5 %: the cut counts bonds whose mid-height lies in the window (discreteness of rows).
      CHECK(per_height == Approx(2 * std::numbers::pi * (p * r_m + tension)).epsilon(0.05));
    }
  }
}

TEST_CASE("membrane on a rigid core: bitwise thread invariance", "[regression][membrane][threads]") {
  auto run = [](std::size_t threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    auto s = settled_on_core(AreaConvention::centre, 2e6, true, 600, 0.010, 0.04);
    const auto& ps = s.sim->particles();
    std::vector<Real> out;
    for (std::size_t i = 0; i < ps.size(); ++i) out.insert(out.end(), {ps.x[i], ps.y[i], ps.vz[i], ps.radius[i]});
    out.push_back(s.mem->volume(AreaConvention::centre));
    return out;
  };
  const auto a = run(1), b = run(2), c = run(4);
  CHECK(a == b);
  CHECK(a == c);
}
