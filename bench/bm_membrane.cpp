// Membrane benchmarks on the reference triaxial scene (docs/model.md §5.1): 7250 sample spheres
// (d in [2, 4] mm, R0 = 25 mm) inside the 105 x 121 bonded membrane, parallel-bonded, at 1 MPa.
// BM_membrane_update: per-row reductions + pressure + hoop relief (Membrane::update).
// BM_ring_bonds: the membrane's contact bonds (RingBonds::compute: forces, breakage test, per-ball
// resultants into the applied arrays). Warm and without stepping: the positions do not move between
// calls, so n_old (from x - v dt) is not the normal the stored shear force was made perpendicular
// to, and most lanes take rotate_shear's slow magnitude restore (measured: 74 % of lane blocks,
// against 1e-5 in real steps): read it as an upper bound, and BM_membrane_share as the cost.
// BM_membrane_own: both, as the force hook runs them (the membrane's own work per step): update
// without ball forces, then the ring kernel, which assigns pressure + bond resultant row by row
// (update_us in BM_membrane_share is that first part, ring_us includes the pressure forces).
// BM_bonds_compute / BM_bond_kernel: the bond store's phase, now the sample's parallel bonds only.
// BM_triax_step: a full Simulation::step() of the scene (everything). The membrane's share of a
// step is BM_membrane_own / BM_triax_step (or (update + ring bonds) / step); one run gives both.
// BM_membrane_own_product / BM_triax_step_product: the same on the product's membrane
// (MembraneParams{}: latex bonds between rows, inter-row shear hoop relief), the others keep
// legacy_defaults() for comparable numbers across the project's history.
// BM_membrane_share: the same ratio timed inside full steps (the membrane's hook replicated with a
// clock around update + ring bonds): the in-step cost with the caches as a step leaves them, and a
// ratio immune to the VM's speed drifting between benchmarks. It runs last (it keeps its hook).
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <chrono>
#include <cstdio>
#include <memory>
#include "triax_scene.hpp"

namespace {
using namespace dem;

using bench::TriaxScene;

// MembraneParams' defaults before issue 17 (linear bonds between rows): the scene every benchmark
// here has measured since, comparable numbers.
TriaxScene& scene() {
  static TriaxScene s = bench::build_triax_scene(membrane::legacy_defaults());
  return s;
}

// The product's membrane (MembraneParams{}: latex bonds between rows with their compression cut,
// the inter-row shear hoop relief, the force trigger): what a triax run steps. Built on first use.
TriaxScene& product_scene() {
  static TriaxScene s = bench::build_triax_scene(membrane::MembraneParams{});
  return s;
}

void BM_membrane_update(benchmark::State& state) {
  auto& s = scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) {
    s.mem->update();
    benchmark::DoNotOptimize(s.sim->particles().ax.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(s.mem->n_balls()));
  state.counters["rows"] = static_cast<double>(s.mem->grid().rows);
  state.counters["cols"] = static_cast<double>(s.mem->grid().cols);
}

// The membrane's contact bonds: the ring-array kernel, as the force hook calls it.
void BM_ring_bonds(benchmark::State& state) {
  auto& s = scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  auto& rb = s.mem->ring_bonds();
  for (auto _ : state) {
    rb.compute(*s.sim, membrane::RingBonds::Apply{true, false});
    benchmark::DoNotOptimize(s.sim->particles().ax.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(rb.size()));
  state.counters["bonds"] = static_cast<double>(rb.size());
}

// The membrane's own work per step: update (reductions, bands, pressure, end rings, relief) + ring bonds.
// Scene: scene (legacy_defaults) or product_scene (what a triax run's membrane costs).
template <TriaxScene& (*Scene)()> void membrane_own(benchmark::State& state) {
  auto& s = Scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  auto& rb = s.mem->ring_bonds();
  for (auto _ : state) {
    s.mem->update(/*ball_forces=*/false);  // as Membrane::compute: the ring kernel assigns pressure + bonds
    rb.compute(*s.sim, s.mem->fused_ring_apply());
    benchmark::DoNotOptimize(s.sim->particles().ax.data());
  }
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(s.mem->n_balls()));
}
void BM_membrane_own(benchmark::State& state) { membrane_own<scene>(state); }
void BM_membrane_own_product(benchmark::State& state) { membrane_own<product_scene>(state); }

// The bond store's phase (the sample's parallel bonds: kernel, checks, gather, bookkeeping).
void BM_bonds_compute(benchmark::State& state) {
  auto& s = scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) s.bonds->compute();
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(s.bonds->size()));
  state.counters["bonds"] = static_cast<double>(s.bonds->size());
}

// The bond-force kernel alone over the store's bonds (no checks, gather or energy).
void BM_bond_kernel(benchmark::State& state, const char* /*which*/) {
  auto& s = scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  const auto& ps = s.sim->particles();
  const kernels::BodyView body{ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(), ps.vy.data(),
                               ps.vz.data(), ps.wx.data(), ps.wy.data(), ps.wz.data(), ps.radius.data()};
  const kernels::BondView bv = s.bonds->view();
  const std::size_t b0 = 0, b1 = s.bonds->size();
  const Real dt = s.sim->params().dt;
  for (auto _ : state) {
    kernels::for_each_block(b1 - b0, s.bonds->grain_bonds, [&](kernels::BlockRange r) {
      kernels::compute_bond_forces_simd<true>(kernels::BlockRange{b0 + r.begin, b0 + r.end}, body, bv, dt);
    });
  }
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(b1 - b0));
  state.counters["bonds"] = static_cast<double>(b1 - b0);
}

// A full Simulation::step() of the scene.
template <TriaxScene& (*Scene)()> void triax_step(benchmark::State& state) {
  auto& s = Scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) s.sim->step();
  const double n = static_cast<double>(s.sim->particles().size());
  state.counters["particle_steps_per_second"] =
      benchmark::Counter(n * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["particles"] = n;
}
void BM_triax_step(benchmark::State& state) { triax_step<scene>(state); }
void BM_triax_step_product(benchmark::State& state) { triax_step<product_scene>(state); }

// In-step timing: the membrane's force module replicated (Membrane::compute) with a clock between
// its two parts, put in the membrane's place, so that it runs exactly where and as cold as in a real
// step (after the contact phase has streamed through the pair lists).
struct TimedMembrane final : core::ForceModule {
  TriaxScene* s = nullptr;
  double own = 0, update = 0;
  explicit TimedMembrane(TriaxScene* sc) : s(sc) {}
  core::ForceOrder order() const noexcept override { return s->mem->order(); }
  const char* name() const noexcept override { return "membrane (timed)"; }
  core::IndexRange assigned_range() const noexcept override { return s->mem->assigned_range(); }
  void compute(core::Simulation& sim) override {
    const auto t0 = std::chrono::steady_clock::now();
    s->mem->update(/*ball_forces=*/false);
    const auto t1 = std::chrono::steady_clock::now();
    s->mem->ring_bonds().compute(sim, s->mem->fused_ring_apply());  // + the balls' pressure forces
    own += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    update += std::chrono::duration<double>(t1 - t0).count();
  }
  void book_energy(core::Simulation& sim, const core::InternalForces& in) override { s->mem->book_energy(sim, in); }
  void add_stiffness(const core::Simulation& sim, std::span<Real> k_tr, std::span<Real> k_rot) const override {
    s->mem->add_stiffness(sim, k_tr, k_rot);
  }
};

// The membrane's share of full steps, timed inside the steps (BM_membrane_own runs with warm caches).
void BM_membrane_share(benchmark::State& state) {
  auto& s = scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  TimedMembrane timing(&s);
  auto& ring = s.mem->ring_bonds();
  const auto rotation = ring.shear_rotation;
  ring.shear_rotation =
      state.range(1) ? membrane::RingBonds::ShearRotation::first_order : membrane::RingBonds::ShearRotation::exact;
  s.sim->remove_force_module(*s.mem);  // the same work, timed, in its place
  s.sim->add_force_module(timing);
  double step = 0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    s.sim->step();
    step += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  const double n = static_cast<double>(state.iterations());
  state.counters["own_us"] = 1e6 * timing.own / n;
  state.counters["update_us"] = 1e6 * timing.update / n;
  state.counters["ring_us"] = 1e6 * (timing.own - timing.update) / n;
  state.counters["step_us"] = 1e6 * step / n;
  state.counters["share_percent"] = 100 * timing.own / step;
  ring.shear_rotation = rotation;
  s.sim->remove_force_module(timing);
  s.sim->add_force_module(*s.mem);
}

BENCHMARK(BM_membrane_update)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_ring_bonds)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_membrane_own)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_bonds_compute)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_bond_kernel, sample, "sample")
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_triax_step)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond)
    ->MinTime(2.0);
BENCHMARK(BM_membrane_own_product)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_triax_step_product)
    ->ArgName("threads")
    ->Arg(1)
    ->Arg(2)
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond)
    ->MinTime(2.0);
// first_order: the membrane bonds' shear rotation (RingBonds::ShearRotation: 0 exact, 1 first order).
BENCHMARK(BM_membrane_share)
    ->ArgNames({"threads", "first_order"})
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond)
    ->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
