// docs/model.md §7 case 5 (the paper's Fig. 4 failure modes): at 12 MPa a membrane far below the
// stiffness threshold (0.1 MN/m) triggers the penetration / sliding-apart monitors; the reference
// membrane (1 MN/m, d_m = 2/3 d_min) stays silent. (Balls twice as large did not make sample
// spheres poke through in this sample; see the membrane issue's notes.)
#include <catch2/catch.hpp>
#include <cmath>
#include <limits>
#include <set>
#include "support/sample_scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {
// Also checks the monitor against its measure at every check: a sheet-depth penetration event
// (limit = penetration_depth_limit x r_m) fires iff max_penetration_depth() exceeds the limit; the
// largest depth seen (over r_m) goes to max_depth.
std::set<int> run_to_12mpa(Real k_m, Real diameter_ratio, std::size_t& n_events, std::string& first, Real& max_depth,
                           Real depth_limit = 0.1) {
  membrane::MembraneParams mp = membrane::legacy_defaults();  // the engine defaults this test was written on
  mp.k_n = mp.k_s = k_m;
  mp.diameter_ratio = diameter_ratio;
  mp.penetration_depth_limit = depth_limit;
  auto s = make_sample_in_membrane(700, 0.015, mp);
  max_depth = -std::numeric_limits<Real>::infinity();
  std::set<int> kinds;
  n_events = 0;
  const int ramp = 4000, hold = 4000;
  for (int step = 0; step < ramp + hold; step += 250) {
    s.mem->set_pressure(12e6 * std::min(1.0, static_cast<double>(step) / ramp));
    s.sim->run(250);
    const Real depth = s.mem->max_penetration_depth(), r_m = s.mem->ball_radius0();
    max_depth = std::max(max_depth, depth);
    bool sheet_event = false;
    for (const auto& e : s.mem->check_health()) {
      if (n_events++ == 0) first = e.describe();
      kinds.insert(e.kind);
      if (e.kind == membrane::MonitorEvent::penetration && std::fabs(e.limit - depth_limit * r_m) < 1e-12 * r_m) {
        sheet_event = true;
        CHECK(e.value / r_m <= depth * (1 + 1e-12));  // the event's depth is at most the largest
      }
    }
    CHECK(sheet_event == (depth > depth_limit));
  }
  return kinds;
}
}  // namespace

TEST_CASE("case 5: monitors fire for bad membranes at 12 MPa and stay silent for the reference",
          "[validation][membrane][monitor]") {
  std::size_t n = 0;
  std::string first;
  Real depth = 0;
  SECTION("reference membrane: silent") {
    const auto kinds = run_to_12mpa(1e6, 2.0 / 3.0, n, first, depth);
    INFO(first);
    CHECK(n == 0);
    // touching, and every ball outside the spheres it confines: a sphere centre at least ~r_s + r_m
    // inside the sheet, so depth / r_m well below 0 (the limit 0.1) and above -(1 + d_max / d_m) - 1
    CHECK(depth < -0.5);
    CHECK(depth > -6);
  }
  SECTION("k_m = 0.1 MN/m: penetration or sliding apart detected") {
    const auto kinds = run_to_12mpa(1e5, 2.0 / 3.0, n, first, depth);
    INFO(first);
    CHECK(n > 0);
    CHECK((kinds.count(membrane::MonitorEvent::penetration) + kinds.count(membrane::MonitorEvent::gap) +
           kinds.count(membrane::MonitorEvent::radial_scatter)) > 0);
  }
}
