// Neighbour search: completeness against brute force (size ratio 1:4), exclusions, block order,
// and shear history preserved across rebuilds and spatial re-sorts.
#include <catch2/catch.hpp>
#include <set>
#include "dem/core/rng.hpp"
#include "support/scenes.hpp"

using namespace dem;
using namespace dem::test;

TEST_CASE("pair list equals brute force for polydisperse radii 1:4", "[unit][neighbor]") {
  SimParams p = exact_params(1e-7);
  p.skin = 2e-4;
  Simulation sim(p);
  std::vector<ParticleSpec> specs;
  for (std::uint64_t i = 0; i < 1500; ++i) {
    const Real r = 0.0005 + 0.0015 * core::uniform01(3, 0, i);  // 0.5 .. 2 mm
    specs.push_back(
        sphere(0.05 * core::uniform01(3, 1, i), 0.05 * core::uniform01(3, 2, i), 0.05 * core::uniform01(3, 3, i), r));
  }
  sim.add_particles(specs);
  sim.step();
  const auto& ps = sim.particles();
  std::set<std::pair<Index, Index>> brute, listed;
  for (std::size_t a = 0; a < ps.size(); ++a)
    for (std::size_t b = a + 1; b < ps.size(); ++b) {
      const Real dx = ps.x0[a] - ps.x0[b], dy = ps.y0[a] - ps.y0[b], dz = ps.z0[a] - ps.z0[b];
      const Real cut = ps.radius[a] + ps.radius[b] + p.skin;
      if (dx * dx + dy * dy + dz * dz < cut * cut) brute.insert({ps.id[a], ps.id[b]});
    }
  const auto& pl = sim.pairs();
  for (std::size_t c = 0; c < pl.size(); ++c) {
    Index a = ps.id[pl.i[c]], b = ps.id[pl.j[c]];
    CHECK(pl.i[c] < pl.j[c]);
    if (a > b) std::swap(a, b);
    listed.insert({std::min(a, b), std::max(a, b)});
  }
  std::set<std::pair<Index, Index>> brute_sorted;
  for (auto [a, b] : brute) brute_sorted.insert({std::min(a, b), std::max(a, b)});
  CHECK(listed.size() == pl.size());  // no duplicates
  CHECK(listed == brute_sorted);
  CHECK(brute_sorted.size() > 100);
}

TEST_CASE("group exclusion and non-sortable block order", "[unit][neighbor]") {
  SimParams p = exact_params(1e-7);
  p.sort_every_rebuilds = 1;
  Simulation sim(p);
  std::vector<ParticleSpec> a, m;
  for (int i = 0; i < 20; ++i) a.push_back(sphere(0.0019 * (19 - i), 0, 0, 0.001));
  for (int i = 0; i < 20; ++i) {
    auto s = sphere(0.0019 * (19 - i), 0.003, 0, 0.001);
    s.group = 1;
    m.push_back(s);
  }
  sim.add_particles(a, true);
  sim.add_particles(m, false);  // like the membrane ring array: must keep its order
  sim.exclude_group_pair(1, 1);
  sim.step();
  const auto& ps = sim.particles();
  for (std::size_t i = 20; i < 40; ++i) CHECK(ps.id[i] == i);  // untouched
  bool sorted_changed = false;
  for (std::size_t i = 0; i < 20; ++i) sorted_changed |= ps.id[i] != i;
  CHECK(sorted_changed);
  const auto& pl = sim.pairs();
  std::size_t n11 = 0, n00 = 0;
  for (std::size_t c = 0; c < pl.size(); ++c) {
    const bool g1 = ps.group[pl.i[c]] == 1, g2 = ps.group[pl.j[c]] == 1;
    n11 += g1 && g2;
    n00 += !g1 && !g2;
  }
  CHECK(n11 == 0);
  CHECK(n00 == 19);
}

namespace {
// Runs a frictional sheared packing; returns resultant forces indexed by id.
std::vector<Real> run_sheared(bool rebuild_every_step, std::uint64_t& rebuilds, bool rolling = false) {
  SimParams p;
  if (rolling) p.rolling = {0.2, 0.3};  // rolling resistance: its torque history must follow too
  p.dt = 2e-6;
  p.skin = 2e-4;
  p.gravity = {0, 0, -1000};
  p.sort_every_rebuilds = 1;
  p.check_timestep = false;
  Simulation sim(p);
  add_random_packing(sim, 400, 0.002, 0.003, 11);
  // Identical settling in both runs (bitwise the same state), then shear the floor.
  sim.run(2000);
  SimParams shear = p;
  shear.skin = rebuild_every_step ? 2e-4 : 2e-2;  // the large skin never triggers a rebuild
  sim.set_params(shear);
  sim.request_rebuild();
  sim.step();
  for (int s = 0; s < 300; ++s) {
    if (rebuild_every_step) sim.request_rebuild();
    sim.set_wall_velocity(0, {0.05, 0.02, 0});
    sim.step();
  }
  rebuilds = sim.n_rebuilds();
  const auto& ps = sim.particles();
  std::vector<Real> f(3 * ps.size());
  for (std::size_t i = 0; i < ps.size(); ++i) {
    f[3 * ps.id[i]] = ps.fx[i], f[3 * ps.id[i] + 1] = ps.fy[i], f[3 * ps.id[i] + 2] = ps.fz[i];
  }
  if (rolling) {  // the moments (by id) carry the rolling torques
    const std::size_t n = 3 * ps.size();
    f.resize(2 * n);
    for (std::size_t i = 0; i < ps.size(); ++i)
      f[n + 3 * ps.id[i]] = 1e3 * ps.tx[i], f[n + 3 * ps.id[i] + 1] = 1e3 * ps.ty[i],
                f[n + 3 * ps.id[i] + 2] = 1e3 * ps.tz[i];
  }
  return f;
}
}  // namespace

TEST_CASE("shear history survives neighbour rebuilds and spatial re-sorts", "[unit][neighbor]") {
  // A run whose pair list is rebuilt and re-sorted every step of the shear phase against one that is
  // never rebuilt in that phase. If the history were lost or mis-oriented at a rebuild the shear
  // forces would differ at O(1).
  std::uint64_t r_a = 0, r_b = 0;
  const auto fa = run_sheared(false, r_a);
  const auto fb = run_sheared(true, r_b);
  CHECK(r_b > r_a + 250);
  // Tolerance: re-sorting changes the gather summation order, so the runs differ by round-off
  // amplified over 300 steps; relative to the mean force, 1e-6 separates round-off from lost history.
  Real mean = 0, max_diff = 0;
  for (std::size_t q = 0; q < fa.size(); ++q) mean += std::fabs(fa[q]) / static_cast<Real>(fa.size());
  for (std::size_t q = 0; q < fa.size(); ++q) max_diff = std::max(max_diff, std::fabs(fa[q] - fb[q]));
  INFO("mean |f| = " << mean << ", max diff = " << max_diff);
  CHECK(max_diff < 1e-6 * mean);
}

TEST_CASE("rolling torque history survives neighbour rebuilds and spatial re-sorts", "[unit][neighbor][rolling]") {
  // As above with rolling resistance: a lost or mis-oriented rolling spring changes the moments at O(1).
  std::uint64_t r_a = 0, r_b = 0;
  const auto fa = run_sheared(false, r_a, true);
  const auto fb = run_sheared(true, r_b, true);
  CHECK(r_b > r_a + 250);
  Real mean = 0, max_diff = 0;
  for (std::size_t q = 0; q < fa.size(); ++q) mean += std::fabs(fa[q]) / static_cast<Real>(fa.size());
  for (std::size_t q = 0; q < fa.size(); ++q) max_diff = std::max(max_diff, std::fabs(fa[q] - fb[q]));
  INFO("mean |f|, |1e3 t| = " << mean << ", max diff = " << max_diff);
  CHECK(max_diff < 1e-6 * mean);
}

TEST_CASE("a checkpoint of a Hertz-Mindlin scene with rolling resistance resumes bit-identically",
          "[unit][neighbor][hertz][rolling]") {
  // The law's constants and the rolling history are state: a run saved, loaded into a default
  // (linear) Simulation and continued equals the uninterrupted run bit for bit.
  SimParams p;
  p.dt = 2e-6, p.skin = 2e-4, p.gravity = {0, 0, -1000}, p.check_timestep = false, p.track_energy = true;
  p.contact_law = ContactLawKind::hertz_mindlin;
  p.hertz_mindlin = {1e9, 0.3, 0.5};
  p.has_viscous = true;
  p.rolling = {0.2, 0.3};
  auto state = [](const Simulation& s) {
    const auto& ps = s.particles();
    std::vector<Real> out;
    for (std::size_t i = 0; i < ps.size(); ++i) out.insert(out.end(), {ps.x[i], ps.vz[i], ps.wx[i], ps.ty[i]});
    out.insert(out.end(), s.pairs().mr_y.begin(), s.pairs().mr_y.end());
    out.push_back(s.energy().total());
    return out;
  };
  Simulation a(p);
  add_random_packing(a, 300, 0.002, 0.003, 3);
  a.run(1500);
  a.set_wall_velocity(0, {0.05, 0, 0});
  a.run(100);
  OutArchive ar;
  a.save_state(ar);
  a.run(400);
  Simulation b;  // the default law: the checkpoint brings its own
  InArchive in(ar.bytes(), "test");
  b.load_state(in);
  CHECK(b.params().contact_law == ContactLawKind::hertz_mindlin);
  b.run(400);
  CHECK(state(a) == state(b));
  CHECK(b.n_rebuilds() == a.n_rebuilds());
}
