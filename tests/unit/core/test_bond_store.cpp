// BondStore bookkeeping: ids survive re-sorts, pair exclusion, installation, validation, the timestep
// stiffness hook, and "no bonds = unchanged engine".
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <numbers>
#include "dem/core/bond_store.hpp"
#include "support/scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {
ParallelBondParams pbond() {
  ParallelBondParams b;
  b.r_bar = 1e-3;
  b.k_n_bar = b.k_s_bar = 3.183e12;
  b.sigma_c = b.tau_c = 15.915e6;
  return b;
}
// Simple cubic lattice of side^3 touching balls of radius r (spacing 2 r); group = 1 if x index odd.
std::vector<ParticleSpec> cubic(int side, Real r) {
  std::vector<ParticleSpec> v;
  for (int z = 0; z < side; ++z)
    for (int y = 0; y < side; ++y)
      for (int x = 0; x < side; ++x) {
        auto s = sphere(2 * r * x, 2 * r * y, 2 * r * z, r);
        s.group = static_cast<std::uint8_t>(x % 2);
        v.push_back(s);
      }
  return v;
}
}  // namespace

TEST_CASE("bond store: install_parallel_bonds bonds every touching pair of the groups", "[unit][bonds]") {
  Simulation sim(exact_params(1e-7));
  BondStore bonds(sim);
  sim.add_particles(cubic(3, 1e-3));
  SECTION("all pairs of one lattice: 3 * 3 * 3 * 2 = 54 bonds") {
    // Groups 0 and 1: every lattice edge joins an even and an odd x index only along x, so bond
    // (0,0), (1,1) and (0,1) to get all 54.
    std::size_t n = bonds.install_parallel_bonds(0, 0, 1e-9, pbond());
    n += bonds.install_parallel_bonds(1, 1, 1e-9, pbond());
    n += bonds.install_parallel_bonds(0, 1, 1e-9, pbond());
    CHECK(n == 54);
    CHECK(bonds.size() == 54);
    CHECK(bonds.n_intact() == 54);
    CHECK(bonds.n_intact(BondKind::parallel) == 54);
    CHECK(bonds.install_parallel_bonds(0, 1, 1e-9, pbond()) == 0);  // no duplicates
    for (std::size_t c = 0; c < bonds.size(); ++c) CHECK(bonds.id_a[c] < bonds.id_b[c]);
  }
  SECTION("cross-group only: the 2 * 3 * 3 = 18 x-edges") {
    CHECK(bonds.install_parallel_bonds(0, 1, 1e-9, pbond()) == 18);
  }
  SECTION("a gap tolerance reaches diagonal neighbours only when it spans 2(sqrt 2 - 1) r") {
    // + the cross-group face diagonals (dx = 1 with dy or dz = 1): 24 in xy + 24 in xz.
    CHECK(bonds.install_parallel_bonds(0, 1, 0.9e-3, pbond()) == 18 + 48);
  }
}

TEST_CASE("bond store: strength scatter draws one factor per pair, N(1, cov) floored at 0.1", "[unit][bonds]") {
  // cov = 0 is the paper's uniform strength, exactly
  CHECK(bond_strength_factor(3, 7, 0, 1) == 1);
  // a factor of the pair only: either order, the same bits; another seed, another factor
  CHECK(bond_strength_factor(3, 7, 0.25, 1) == bond_strength_factor(7, 3, 0.25, 1));
  CHECK(bond_strength_factor(3, 7, 0.25, 1) != bond_strength_factor(3, 7, 0.25, 2));
  // the statistics over 200,000 pairs. The sample mean of N(1, 0.25) has a standard error of
  // 0.25 / sqrt(2e5) = 5.6e-4: 3e-3 is 5 of them. The sample standard deviation's standard error is
  // 0.25 / sqrt(2 * 2e5) = 4e-4: 2e-3 is 5 of them. Below the floor (z < -3.6): the Irwin-Hall tail
  // is ~6e-5, so at most a few dozen of 2e5.
  const int n = 200000;
  double sum = 0, sum2 = 0, lo = 10;
  int floored = 0;
  for (int k = 0; k < n; ++k) {
    const double f = bond_strength_factor(static_cast<Index>(k), static_cast<Index>(k + 1 + k % 13), 0.25, 1);
    sum += f, sum2 += f * f, lo = std::min(lo, f);
    floored += f == 0.1;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  CHECK(std::abs(mean - 1) < 3e-3);
  CHECK(std::abs(sd - 0.25) < 2e-3);
  CHECK(lo >= 0.1);
  CHECK(floored < 50);
  // at cov 0.5 the floor holds the tail z < -1.8 (3.6 % of a normal): between 3 and 4.5 %
  int floored_half = 0;
  for (int k = 0; k < n; ++k)
    floored_half += bond_strength_factor(static_cast<Index>(k), static_cast<Index>(k + 1), 0.5, 9) == 0.1;
  CHECK(floored_half > 0.03 * n);
  CHECK(floored_half < 0.045 * n);
}

TEST_CASE("bond store: install_parallel_bonds scales both strengths of a bond by its pair's factor", "[unit][bonds]") {
  Simulation sim(exact_params(1e-7));
  BondStore bonds(sim);
  sim.add_particles(cubic(3, 1e-3));
  auto bp = pbond();
  bp.strength_cov = 0.3, bp.strength_seed = 5;
  REQUIRE(bonds.install_parallel_bonds(0, 1, 1e-9, bp) == 18);
  bool any_differs = false;
  for (std::size_t c = 0; c < bonds.size(); ++c) {
    const Real f = bond_strength_factor(bonds.id_a[c], bonds.id_b[c], 0.3, 5);
    CHECK(bonds.strength_n[c] == f * bp.sigma_c);
    CHECK(bonds.strength_s[c] == f * bp.tau_c);
    any_differs = any_differs || f != 1;
  }
  CHECK(any_differs);
}

TEST_CASE("bond store: bonds follow their particles through re-sorts and rebuilds", "[unit][bonds]") {
  SimParams p;
  p.dt = 1e-7;
  p.skin = 1e-5;
  p.sort_every_rebuilds = 1;
  p.check_timestep = false;
  Simulation sim(p);
  BondStore bonds(sim);
  // Reverse spatial order so the first re-sort permutes the store.
  std::vector<ParticleSpec> v;
  for (int k = 9; k >= 0; --k) v.push_back(sphere(2e-3 * k, 0, 0, 1e-3));
  sim.add_particles(v);
  bonds.add_contact_bond(3, 4);
  REQUIRE(bonds.install_parallel_bonds(0, 0, 1e-9, pbond()) == 8);  // the 9 chain links but (3, 4)
  auto& ps = sim.particles();
  for (std::size_t i = 0; i < ps.size(); ++i) ps.vx[i] = 0.01 * static_cast<Real>(ps.id[i] % 3);
  for (int k = 0; k < 5; ++k) {
    sim.run(20);
    sim.request_rebuild();
  }
  REQUIRE(sim.n_rebuilds() > 2);
  bool permuted = false;
  for (std::size_t i = 0; i < ps.size(); ++i) permuted |= ps.id[i] != i;
  CHECK(permuted);
  for (std::size_t c = 0; c < bonds.size(); ++c) {
    CHECK(ps.id[bonds.i[c]] == bonds.id_a[c]);
    CHECK(ps.id[bonds.j[c]] == bonds.id_b[c]);
  }
}

TEST_CASE("bond store: contact-bonded pairs leave the pair list, parallel-bonded pairs stay", "[unit][bonds]") {
  Simulation sim(exact_params(1e-7));
  BondStore bonds(sim);
  sim.add_particles(
      std::vector<ParticleSpec>{sphere(0, 0, 0, 1e-3), sphere(2e-3, 0, 0, 1e-3), sphere(4e-3, 0, 0, 1e-3)});
  bonds.add_contact_bond(0, 1);
  bonds.add_parallel_bond(1, 2, pbond());
  sim.step();
  REQUIRE(sim.pairs().size() == 1);
  const auto& ps = sim.particles();
  CHECK(Simulation::id_pair_key(ps.id[sim.pairs().i[0]], ps.id[sim.pairs().j[0]]) == Simulation::id_pair_key(1, 2));
  CHECK(sim.params().has_applied_forces);
}

TEST_CASE("bond store: misuse is rejected with a message", "[unit][bonds]") {
  Simulation sim(exact_params(1e-7));
  BondStore bonds(sim);
  sim.add_particles(std::vector<ParticleSpec>{sphere(0, 0, 0, 1e-3), sphere(2e-3, 0, 0, 1e-3)});
  CHECK_THROWS_AS(bonds.add_contact_bond(0, 0), InvalidInput);
  CHECK_THROWS_AS(bonds.add_contact_bond(0, 7), InvalidInput);
  bonds.add_contact_bond(1, 0);
  CHECK_THROWS_AS(bonds.add_parallel_bond(0, 1, pbond()), InvalidInput);  // already bonded
  ParallelBondParams bad = pbond();
  bad.r_bar = 0;
  CHECK_THROWS_AS(bonds.add_parallel_bond(0, 1, bad), InvalidInput);
}

TEST_CASE("bond store: the critical timestep includes bond stiffness (docs/model.md 4.7)", "[unit][bonds]") {
  const Real r = 1.5e-3;
  Simulation sim(exact_params(1e-7));
  BondStore bonds(sim);
  // Linear springs off so only the bond counts.
  sim.add_particles(std::vector<ParticleSpec>{sphere(0, 0, 0, r, 0, 0), sphere(2 * r, 0, 0, r, 0, 0)});
  CHECK(std::isinf(sim.critical_timestep()));
  const auto b = pbond();
  bonds.add_parallel_bond(0, 1, b);
  const Real A = std::numbers::pi * 1e-6, I = A * 1e-6 / 4, J = A * 1e-6 / 2;
  const Real m = sphere_mass(r), inertia = 0.4 * m * r * r;
  const Real k_tr = (b.k_n_bar + b.k_s_bar) * A;
  const Real k_rot = b.k_n_bar * I + b.k_s_bar * J + b.k_s_bar * A * r * r;
  const Real expect = std::min(std::sqrt(m / k_tr), std::sqrt(inertia / k_rot));
  CHECK(sim.critical_timestep() == Approx(expect).epsilon(1e-12));
  // A contact bond adds K_n + K_s and K_s l^2.
  Simulation sim2(exact_params(1e-7));
  BondStore bonds2(sim2);
  sim2.add_particles(std::vector<ParticleSpec>{sphere(0, 0, 0, r, 0, 0), sphere(2 * r, 0, 0, r, 0, 0)});
  bonds2.add_contact_bond(0, 1, {}, ContactBondStiffness{4e6, 2e6, 0.5});
  const Real expect2 = std::min(std::sqrt(m / 6e6), std::sqrt(inertia / (2e6 * r * r)));
  CHECK(sim2.critical_timestep() == Approx(expect2).epsilon(1e-12));
}

TEST_CASE("bond store: an empty bond store changes nothing (same code path, bitwise)", "[unit][bonds]") {
  auto run = [](bool with_store) {
    SimParams p;
    p.dt = 1e-6;
    p.gravity = {0, 0, -1000};
    p.check_timestep = false;
    p.track_energy = true;
    Simulation sim(p);
    add_random_packing(sim, 100, 0.002, 0.003, 3);
    std::vector<Real> out;
    if (with_store) {
      BondStore bonds(sim);
      CHECK_FALSE(sim.params().has_applied_forces);
      sim.run(300);
    } else {
      sim.run(300);
    }
    const auto& ps = sim.particles();
    for (std::size_t i = 0; i < ps.size(); ++i) out.push_back(ps.x[i]), out.push_back(ps.wz[i]);
    out.push_back(sim.energy().total());
    return out;
  };
  CHECK(run(true) == run(false));
}
