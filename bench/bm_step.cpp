// Macro benchmarks: the full Simulation::step() (rebuild when needed, ball-ball and ball-wall contacts,
// gather, integrate, walls) on the settled peer scene and on the bidisperse mixed scene, at 1 and 2
// TBB threads. Scenes are built (or loaded from the packing cache) and warmed up once per process,
// outside the timed loops; every run keeps stepping the same scene, as the peers' timed phase does.
//
// Counters: particle_steps_per_second = N * steps / wall time (the peers' figure of merit);
// contacts_per_second = (ball-ball + ball-wall contacts with overlap > 0) * steps / wall time, with the
// contact count averaged over the start and end of the run; the plain counters are end-of-run values.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <tbb/version.h>
#include <string>
#include "bench_scenes.hpp"

namespace {

using dem::bench::ContactCounts;
using dem::bench::Damping;
using dem::bench::Scene;

void run_steps(benchmark::State& state, Scene& sc) {
  dem::core::Simulation& sim = *sc.sim;
  const auto threads = static_cast<std::size_t>(state.range(0));
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
  const ContactCounts c0 = dem::bench::count_contacts(sim);
  const std::uint64_t rebuilds0 = sim.n_rebuilds();
  for (auto _ : state) sim.step();
  const ContactCounts c1 = dem::bench::count_contacts(sim);

  const double n = static_cast<double>(sim.particles().size());
  const double iters = static_cast<double>(state.iterations());
  const double contacts = 0.5 * static_cast<double>(c0.ball_ball + c0.ball_wall + c1.ball_ball + c1.ball_wall);
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(sim.particles().size()));
  state.counters["particle_steps_per_second"] = benchmark::Counter(n * iters, benchmark::Counter::kIsRate);
  state.counters["contacts_per_second"] = benchmark::Counter(contacts * iters, benchmark::Counter::kIsRate);
  state.counters["particles"] = n;
  state.counters["contacts"] = static_cast<double>(c1.ball_ball + c1.ball_wall);
  state.counters["contacts_ball_ball"] = static_cast<double>(c1.ball_ball);
  state.counters["pairs"] = static_cast<double>(c1.pairs);
  state.counters["Z_pp"] = 2 * static_cast<double>(c1.ball_ball) / n;
  state.counters["rebuilds"] = static_cast<double>(sim.n_rebuilds() - rebuilds0);
  state.SetLabel(sc.name);
}

void BM_step_peer(benchmark::State& state, Damping d) { run_steps(state, dem::bench::peer_scene(d)); }
void BM_step_mixed(benchmark::State& state) { run_steps(state, dem::bench::mixed_scene()); }

// A peer-scene step costs ~2-4 ms here; 2 s per run gives ~500-1000 steps (a few rebuilds at most).
constexpr double kMinTime = 2.0;

// 1 and 2 TBB threads, wall time, milliseconds, kMinTime per run (every benchmark of this file).
void thread_runs(benchmark::internal::Benchmark* b) {
  b->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()->Unit(benchmark::kMillisecond)->MinTime(kMinTime);
}

BENCHMARK_CAPTURE(BM_step_peer, viscous, Damping::viscous)->Apply(thread_runs);
BENCHMARK_CAPTURE(BM_step_peer, local, Damping::local)->Apply(thread_runs);
BENCHMARK(BM_step_mixed)->Apply(thread_runs);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::AddCustomContext("dem_simd_lanes", std::to_string(dem::kernels::kBatch));
  benchmark::AddCustomContext("tbb_version", TBB_VERSION_STRING);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
