// Bond benchmarks: the per-bond force kernel (micro) and a full bonded Simulation::step (macro) on a
// parallel-bonded packing of ~20,000 spheres with ~6 bonds per particle, at 1 and 2 TBB threads.
//
// Scene (built once per process, untimed): a 27^3 simple cubic lattice of spheres (r = 1.5 mm, radii
// 0.97-1 r, positions jittered by +-1 % r, spacing 2 r), parallel bonds (R̄ = 1 mm, k̄ = 3.183e12 Pa/m,
// unbreakable) to every neighbour within a gap of 0.1 r: 56,862 bonds, 5.8 per particle. Linear contacts
// kn = ks = 1e7, mu = 0.5, local damping 0.7, small random velocities so every bond is loaded.
// Counters: bonds_per_second (micro), particle_steps_per_second (macro), bonds_per_particle.
#include <benchmark/benchmark.h>
#include <algorithm>
#include <tbb/global_control.h>
#include <cstdint>
#include <memory>
#include <vector>
#include "dem/core/bond_store.hpp"
#include "dem/kernels/bond_forces.hpp"
#include "dem/kernels/exec.hpp"

namespace {

using dem::Real;
namespace core = dem::core;
namespace k = dem::kernels;

struct BondedScene {
  std::unique_ptr<core::Simulation> sim;
  std::unique_ptr<core::BondStore> bonds;
};

BondedScene& bonded_scene() {
  static BondedScene sc = [] {
    BondedScene s;
    core::SimParams p;
    p.dt = 1e-7;
    p.skin = 1e-4;
    p.check_timestep = false;
    s.sim = std::make_unique<core::Simulation>(p);
    const int side = 27;
    const Real r = 1.5e-3;
    std::uint64_t state = 2024;
    auto rnd = [&]() {
      state = state * 6364136223846793005ull + 1442695040888963407ull;
      return static_cast<Real>(state >> 11) / static_cast<Real>(1ull << 53);
    };
    std::vector<core::ParticleSpec> v;
    v.reserve(static_cast<std::size_t>(side * side * side));
    for (int z = 0; z < side; ++z)
      for (int y = 0; y < side; ++y)
        for (int x = 0; x < side; ++x) {
          core::ParticleSpec sp;
          sp.x = 2 * r * x + 0.02 * r * (rnd() - 0.5);
          sp.y = 2 * r * y + 0.02 * r * (rnd() - 0.5);
          sp.z = 2 * r * z + 0.02 * r * (rnd() - 0.5);
          sp.radius = r * (0.97 + 0.03 * rnd());
          sp.density = 2650, sp.k_n = sp.k_s = 1e7, sp.mu = 0.5;
          v.push_back(sp);
        }
    s.sim->add_particles(v);
    s.bonds = std::make_unique<core::BondStore>(*s.sim);
    core::ParallelBondParams bp;
    bp.r_bar = 1e-3;
    bp.k_n_bar = bp.k_s_bar = 3.183e12;
    s.bonds->install_parallel_bonds(0, 0, 0.1 * r, bp);
    auto& ps = s.sim->particles();
    for (std::size_t i = 0; i < ps.size(); ++i) {
      ps.vx[i] = 1e-3 * (rnd() - 0.5), ps.vy[i] = 1e-3 * (rnd() - 0.5), ps.vz[i] = 1e-3 * (rnd() - 0.5);
      ps.wx[i] = 0.1 * (rnd() - 0.5), ps.wy[i] = 0.1 * (rnd() - 0.5), ps.wz[i] = 0.1 * (rnd() - 0.5);
    }
    s.sim->run(20);  // neighbour list, bond indices, loaded bonds (untimed)
    return s;
  }();
  return sc;
}

void set_counters(benchmark::State& state, const BondedScene& sc) {
  const double n = static_cast<double>(sc.sim->particles().size());
  state.counters["particles"] = n;
  state.counters["bonds"] = static_cast<double>(sc.bonds->size());
  state.counters["bonds_per_particle"] = 2 * static_cast<double>(sc.bonds->size()) / n;
}

k::BodyView body_view(const core::ParticleStore& ps) {
  return {ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(), ps.vy.data(),
          ps.vz.data(), ps.wx.data(), ps.wy.data(), ps.wz.data(), ps.radius.data()};
}

// Micro: compute_bond_forces over all bonds (fixed blocks of grain_bonds), as compute() runs it.
void BM_compute_bond_forces(benchmark::State& state) {
  BondedScene& sc = bonded_scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  const k::BodyView body = body_view(sc.sim->particles());
  const k::BondView bv = sc.bonds->view();
  const Real dt = sc.sim->params().dt;
  const std::size_t grain = sc.bonds->grain_bonds;
  for (auto _ : state) {
    k::for_each_block(bv.n_bonds, grain, [&](k::BlockRange r) { k::compute_bond_forces<true>(r, body, bv, dt); });
    benchmark::DoNotOptimize(bv.f_x[bv.n_bonds / 2]);
    benchmark::ClobberMemory();
  }
  const auto m = static_cast<benchmark::IterationCount>(bv.n_bonds);
  state.SetItemsProcessed(state.iterations() * m);
  state.counters["bonds_per_second"] = benchmark::Counter(
      static_cast<double>(bv.n_bonds) * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  set_counters(state, sc);
}

// Micro: the vector kernel as Simulation runs it (compute_bond_forces_simd), with a share of the bonds
// broken (chosen by a fixed hash of the bond index, restored afterwards): a sheared cemented sample breaks
// bonds all over the list (the CI sample: 18 % by 0.5 % strain at 1 MPa; full size at 12 MPa: 65 % in
// confinement), so most SIMD batches hold broken and intact bonds together.
[[gnu::noinline]] void simd_bond_pass(const k::BodyView& body, const k::BondView& bv, Real dt, std::size_t grain) {
  k::for_each_block(bv.n_bonds, grain, [&](k::BlockRange r) { k::compute_bond_forces_simd<true>(r, body, bv, dt); });
}
void BM_compute_bond_forces_simd(benchmark::State& state) {
  BondedScene& sc = bonded_scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  const k::BodyView body = body_view(sc.sim->particles());
  const k::BondView bv = sc.bonds->view();
  const std::vector<std::uint8_t> saved(bv.is_intact, bv.is_intact + bv.n_bonds);
  const auto pct = static_cast<std::uint64_t>(state.range(1));
  for (std::size_t b = 0; b < bv.n_bonds; ++b)
    if (((b + 1) * 0x9E3779B97F4A7C15ull >> 40) % 100 < pct) bv.is_intact[b] = 0;
  const Real dt = sc.sim->params().dt;
  for (auto _ : state) {
    simd_bond_pass(body, bv, dt, sc.bonds->grain_bonds);
    benchmark::DoNotOptimize(bv.f_x[bv.n_bonds / 2]);
    benchmark::ClobberMemory();
  }
  std::copy(saved.begin(), saved.end(), bv.is_intact);
  state.counters["bonds_per_second"] = benchmark::Counter(
      static_cast<double>(bv.n_bonds) * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  set_counters(state, sc);
}

// Micro: the whole compute_bonds phase (forces, breakage checks, removals, per-particle gather).
void BM_compute_bonds_phase(benchmark::State& state) {
  BondedScene& sc = bonded_scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) {
    sc.bonds->compute();
    benchmark::ClobberMemory();
  }
  state.counters["bonds_per_second"] = benchmark::Counter(
      static_cast<double>(sc.bonds->size()) * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  set_counters(state, sc);
}

// Macro: a full bonded step (contacts + bonds + gather + integrate).
void BM_bonded_step(benchmark::State& state) {
  BondedScene& sc = bonded_scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) sc.sim->step();
  const double n = static_cast<double>(sc.sim->particles().size());
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(sc.sim->particles().size()));
  state.counters["particle_steps_per_second"] =
      benchmark::Counter(n * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  set_counters(state, sc);
}

BENCHMARK(BM_compute_bond_forces)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_compute_bond_forces_simd)
    ->ArgNames({"threads", "broken_pct"})
    ->Args({1, 0})
    ->Args({1, 10})
    ->Args({1, 50})
    ->Args({1, 90})
    ->Args({1, 100})
    ->Args({2, 50})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_compute_bonds_phase)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_bonded_step)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
