// docs/model.md §7 case 5 (the paper's Fig. 4 failure modes): at 12 MPa a membrane far below the
// stiffness threshold (0.1 MN/m) triggers the penetration / sliding-apart monitors; the reference
// membrane (1 MN/m, d_m = 2/3 d_min) stays silent. (Balls twice as large did not make sample
// spheres poke through in this sample; see the membrane issue's notes.)
#include <catch2/catch.hpp>
#include <set>
#include "support/sample_scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {
std::set<int> run_to_12mpa(Real k_m, Real diameter_ratio, std::size_t& n_events, std::string& first) {
  membrane::MembraneParams mp = membrane::legacy_defaults();  // the engine defaults this test was written on
  mp.k_n = mp.k_s = k_m;
  mp.diameter_ratio = diameter_ratio;
  auto s = make_sample_in_membrane(700, 0.015, mp);
  std::set<int> kinds;
  n_events = 0;
  const int ramp = 4000, hold = 4000;
  for (int step = 0; step < ramp + hold; step += 250) {
    s.mem->set_pressure(12e6 * std::min(1.0, static_cast<double>(step) / ramp));
    s.sim->run(250);
    for (const auto& e : s.mem->check_health()) {
      if (n_events++ == 0) first = e.describe();
      kinds.insert(e.kind);
    }
  }
  return kinds;
}
}  // namespace

TEST_CASE("case 5: monitors fire for bad membranes at 12 MPa and stay silent for the reference",
          "[validation][membrane][monitor]") {
  std::size_t n = 0;
  std::string first;
  SECTION("reference membrane: silent") {
    const auto kinds = run_to_12mpa(1e6, 2.0 / 3.0, n, first);
    INFO(first);
    CHECK(n == 0);
  }
  SECTION("k_m = 0.1 MN/m: penetration or sliding apart detected") {
    const auto kinds = run_to_12mpa(1e5, 2.0 / 3.0, n, first);
    INFO(first);
    CHECK(n > 0);
    CHECK((kinds.count(membrane::MonitorEvent::penetration) + kinds.count(membrane::MonitorEvent::gap) +
           kinds.count(membrane::MonitorEvent::radial_scatter)) > 0);
  }
}
