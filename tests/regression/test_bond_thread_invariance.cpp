// Bitwise thread invariance of a bond-breakage cascade (docs/model.md §7.4): a compressed bonded cluster
// gives the identical breakage log and final state at 1, 2 and 4 threads.
#include <catch2/catch.hpp>
#include <set>
#include <tbb/global_control.h>
#include "support/bond_scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {
struct RunResult {
  std::vector<Real> state;
  std::vector<BreakRecord> log;
  std::size_t n_broken = 0, n_bonds = 0;
};
RunResult run_cluster(std::size_t threads) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  SimParams prm;
  prm.dt = 1e-7;
  prm.skin = 2e-4;
  prm.local_damping = 0.3;
  prm.track_energy = true;
  prm.grain_pairs = 2 * dem::kernels::kLanes;  // small blocks: 2 and 4 threads really split the work
  prm.grain_particles = 2 * dem::kernels::kLanes;
  BondedCluster cl(prm, 6, 3e6, 0.5, 1e-6);
  cl.bonds.grain_bonds = 16;
  const Real dt = 0.5 * cl.sim.critical_timestep();
  cl.sim.set_timestep(dt);
  cl.sim.run(4000);
  RunResult out;
  const auto& ps = cl.sim.particles();
  std::vector<std::size_t> by_id(ps.size());
  for (std::size_t i = 0; i < ps.size(); ++i) by_id[ps.id[i]] = i;
  for (std::size_t id = 0; id < ps.size(); ++id) {
    const std::size_t i = by_id[id];
    for (Real x : {ps.x[i], ps.y[i], ps.z[i], ps.vx[i], ps.wy[i], ps.fx[i], ps.tz[i]}) out.state.push_back(x);
  }
  for (std::size_t c = 0; c < cl.bonds.size(); ++c)
    for (Real x : {cl.bonds.fn_bar[c], cl.bonds.fs_x[c], cl.bonds.ms_y[c], cl.bonds.mn_bar[c]}) out.state.push_back(x);
  out.state.push_back(cl.sim.energy().total());
  out.state.push_back(cl.sim.wall_props(1).force[2]);
  out.log = cl.bonds.breakage_log();
  out.n_broken = cl.bonds.n_broken();
  out.n_bonds = cl.bonds.size();
  return out;
}
bool same_log(const std::vector<BreakRecord>& a, const std::vector<BreakRecord>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k)
    if (a[k].step != b[k].step || a[k].bond != b[k].bond || a[k].mode != b[k].mode || a[k].x != b[k].x ||
        a[k].y != b[k].y || a[k].z != b[k].z || a[k].energy != b[k].energy)
      return false;
  return true;
}
}  // namespace

TEST_CASE("bonds: breakage cascade is bitwise identical at 1, 2 and 4 threads", "[regression][bonds][threads]") {
  const auto r1 = run_cluster(1);
  const auto r2 = run_cluster(2);
  const auto r4 = run_cluster(4);
  INFO("bonds " << r1.n_bonds << ", broken " << r1.n_broken);
  std::set<int> modes;
  for (const auto& rec : r1.log) modes.insert(static_cast<int>(rec.mode));
  INFO("distinct breakage modes " << modes.size());
  REQUIRE(r1.n_broken >= 20);  // a real cascade, with several modes
  REQUIRE(modes.size() >= 2);
  CHECK(same_log(r1.log, r2.log));
  CHECK(same_log(r1.log, r4.log));
  CHECK(r1.state == r2.state);  // bitwise (no NaN in a healthy run)
  CHECK(r1.state == r4.state);
}
