// Membrane benchmarks on the reference triaxial scene (physics.md §5.1): 7250 sample spheres
// (d in [2, 4] mm, R0 = 25 mm) inside the 105 x 121 bonded membrane, parallel-bonded, at 1 MPa.
// BM_membrane_update: per-row reductions + pressure + hoop relief (Membrane::update).
// BM_membrane_bonds: the bond phase (membrane contact bonds + sample parallel bonds).
// BM_triax_step: a full Simulation::step() of the scene (everything). The membrane's share of a
// step is (update + membrane-bond part) / step; bm_membrane prints both so the ratio can be formed
// from one run.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <chrono>
#include <cstdio>
#include <memory>
#include "dem/core/bond_store.hpp"
#include "dem/core/scenes.hpp"
#include "dem/membrane/membrane.hpp"

namespace {
using namespace dem;

struct TriaxScene {
  std::unique_ptr<core::Simulation> sim;
  std::unique_ptr<core::BondStore> bonds;         // sample parallel bonds + membrane contact bonds
  std::unique_ptr<membrane::Membrane> mem;
  std::size_t n_parallel = 0;  // bonds [0, n_parallel) are the sample's, the rest the membrane's
};

TriaxScene& scene() {
  static TriaxScene s = [] {
    TriaxScene t;
    const auto t0 = std::chrono::steady_clock::now();
    core::SimParams p;
    p.skin = 2e-4;
    p.check_timestep = false;
    t.sim = std::make_unique<core::Simulation>(p);
    core::CylinderSampleSpec spec;
    spec.n_particles = 7250;
    spec.radius = 0.025;
    spec.max_consolidation_steps = 20000;  // the timing needs a dense sample, not a perfect one
    const auto smp = core::prepare_cylinder_sample(*t.sim, spec);
    t.bonds = std::make_unique<core::BondStore>(*t.sim);
    core::ParallelBondParams pb;
    pb.r_bar = 1e-3;
    pb.k_n_bar = pb.k_s_bar = 1e7 / (3.141592653589793 * 1e-6);
    pb.sigma_c = pb.tau_c = 15.915e6;
    t.n_parallel = t.bonds->install_parallel_bonds(0, 0, 1e-6, pb);
    membrane::MembraneGeometry g;
    g.r_sample = 0.025;
    g.d_min = 0.002;
    g.bottom_wall = smp.bottom;
    g.top_wall = smp.top;
    t.mem = std::make_unique<membrane::Membrane>(*t.sim, *t.bonds, g, membrane::MembraneParams{});
    t.sim->remove_wall(smp.cylinder);
    t.sim->step();
    core::SimParams q = t.sim->params();
    q.dt = 0.8 * t.sim->critical_timestep();
    t.sim->set_params(q);
    t.mem->set_pressure(1e6);
    t.sim->run(2000);
    std::fprintf(stderr, "triax scene: %zu particles (%zu membrane), %zu bonds, built in %.1f s\n",
                 t.sim->particles().size(), t.mem->n_balls(), t.bonds->size(),
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    return t;
  }();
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

void BM_bonds_compute(benchmark::State& state) {
  auto& s = scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) s.bonds->compute();
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(s.bonds->size()));
  state.counters["bonds"] = static_cast<double>(s.bonds->size());
  state.counters["membrane_bonds"] = static_cast<double>(3 * s.mem->n_balls() - s.mem->grid().cols * 2);
}

// The bond-force kernel over one kind's range only (no checks, gather or energy): splits the bond
// phase between the membrane's implicit contact bonds and the sample's parallel bonds.
void BM_bond_kernel(benchmark::State& state, bool membrane_part) {
  auto& s = scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  const auto& ps = s.sim->particles();
  const kernels::BodyView body{ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(), ps.vy.data(),
                               ps.vz.data(), ps.wx.data(), ps.wy.data(), ps.wz.data(), ps.radius.data()};
  const kernels::BondView bv = s.bonds->view();
  const std::size_t b0 = membrane_part ? s.n_parallel : 0, b1 = membrane_part ? s.bonds->size() : s.n_parallel;
  const Real dt = s.sim->params().dt;
  for (auto _ : state) {
    kernels::for_each_block(b1 - b0, s.bonds->grain_bonds, [&](kernels::BlockRange r) {
      kernels::compute_bond_forces_simd<true>(kernels::BlockRange{b0 + r.begin, b0 + r.end}, body, bv, dt);
    });
  }
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(b1 - b0));
  state.counters["bonds"] = static_cast<double>(b1 - b0);
}

void BM_triax_step(benchmark::State& state) {
  auto& s = scene();
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(0)));
  for (auto _ : state) s.sim->step();
  const double n = static_cast<double>(s.sim->particles().size());
  state.counters["particle_steps_per_second"] =
      benchmark::Counter(n * static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["particles"] = n;
}

BENCHMARK(BM_membrane_update)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_bonds_compute)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_bond_kernel, membrane, true)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_bond_kernel, sample, false)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_triax_step)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMicrosecond)->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
