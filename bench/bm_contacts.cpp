// Micro benchmarks of the step's phases on the settled scenes (built once per process, see
// bench_scenes.hpp). Every benchmark works on a private copy of what it mutates, so the shared scenes
// are left untouched. Argument `threads` (1, 2) caps TBB via tbb::global_control; `scene` is
// 0 = peer scene (viscous variant, as LAMMPS), 1 = mixed scene (local damping, no dashpots).
//
//  BM_rebuild_neighbors       one Simulation::step() that begins with a forced neighbour rebuild
//                             (request_rebuild(); step()). Items = particles. Counter rebuild_ms is the
//                             timed per-iteration wall time minus a plain step measured (untimed,
//                             50 steps) on the same copy just before: the rebuild alone.
//  BM_compute_contact_forces  the ball-ball contact kernel over the whole half pair list, blocked as
//                             in the engine (for_each_block, grain_pairs), scalar and SIMD paths.
//                             Items = pairs (neighbour-list entries, touching or not).
//  BM_compute_contact_forces_law  the same kernel (peer scene, SIMD, 1 thread) with each contact law.
//  BM_gather_forces           per-particle sum of pair and wall-contact forces + gravity. Items = particles.
//  BM_integrate               leap-frog + local damping, reduced as in the engine. Items = particles.
#include <benchmark/benchmark.h>
#include <tbb/global_control.h>
#include <algorithm>
#include <chrono>
#include <string>
#include "bench_scenes.hpp"
#include "dem/kernels/contact_forces.hpp"
#include "dem/kernels/exec.hpp"
#include "dem/kernels/gather.hpp"
#include "dem/kernels/integrate.hpp"

namespace {

using dem::Real;
namespace core = dem::core;
namespace k = dem::kernels;
using dem::bench::Damping;
using dem::bench::Scene;

Scene& scene_of(benchmark::State& state) {
  return state.range(0) == 0 ? dem::bench::peer_scene(Damping::viscous) : dem::bench::mixed_scene();
}

tbb::global_control thread_cap(const benchmark::State& state) {
  return tbb::global_control(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(state.range(1)));
}

k::BodyView body_view(const core::ParticleStore& ps) {
  return {ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(), ps.vy.data(),
          ps.vz.data(), ps.wx.data(), ps.wy.data(), ps.wz.data(), ps.radius.data()};
}

void common_counters(benchmark::State& state, const core::Simulation& sim) {
  const dem::bench::ContactCounts c = dem::bench::count_contacts(sim);
  const double n = static_cast<double>(sim.particles().size());
  state.counters["pairs"] = static_cast<double>(c.pairs);
  state.counters["pairs_per_particle"] = static_cast<double>(c.pairs) / n;
  state.counters["contacts_per_particle"] = static_cast<double>(c.ball_ball) / n;
}

using Clock = std::chrono::steady_clock;

// --- neighbour rebuild -----------------------------------------------------------------------------
void BM_rebuild_neighbors(benchmark::State& state) {
  core::Simulation sim = *scene_of(state).sim;  // private copy: rebuilds re-sort the store
  const auto gc = thread_cap(state);
  constexpr int kPlain = 50;
  sim.run(5);
  const auto t0 = Clock::now();
  sim.run(kPlain);
  const double plain_s = std::chrono::duration<double>(Clock::now() - t0).count() / kPlain;
  const auto t1 = Clock::now();
  for (auto _ : state) {
    sim.request_rebuild();
    sim.step();
  }
  const double per_iter_s =
      std::chrono::duration<double>(Clock::now() - t1).count() / static_cast<double>(state.iterations());
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(sim.particles().size()));
  state.counters["plain_step_ms"] = 1e3 * plain_s;
  state.counters["rebuild_ms"] = 1e3 * (per_iter_s - plain_s);
  common_counters(state, sim);
  state.SetLabel(scene_of(state).name);
}

// --- contact kernel ----------------------------------------------------------------------------------
template <class Features, class Path, class Law = k::ContactLaw<k::LinearSpring>>
void contact_loop(benchmark::State& state, const core::Simulation& sim) {
  core::PairList pl = sim.pairs();  // private copy: the kernel writes shear history and outputs
  const k::PairView pv = pl.view();
  const k::BodyView body = body_view(sim.particles());
  const Real dt = sim.params().dt;
  const std::size_t grain = sim.params().grain_pairs;
  const bool no_tension = sim.params().viscous_no_tension;
  for (auto _ : state) {
    k::for_each_block(pv.n_pairs, grain, [&](k::BlockRange r) {
      k::compute_contact_forces<Law, Features, Path>(r, body, pv, dt, no_tension);
    });
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(pv.n_pairs));
}

template <class Path> void BM_compute_contact_forces(benchmark::State& state) {
  const Scene& sc = scene_of(state);
  const auto gc = thread_cap(state);
  const core::Simulation& sim = *sc.sim;
  const bool rot = sim.params().has_rotation, visc = sim.params().has_viscous;
  // The engine's variant for this scene (energy tracking off, as in the timed runs).
  if (rot && visc) contact_loop<k::ContactFeatures<true, true, false>, Path>(state, sim);
  else if (rot) contact_loop<k::ContactFeatures<true, false, false>, Path>(state, sim);
  else if (visc) contact_loop<k::ContactFeatures<false, true, false>, Path>(state, sim);
  else contact_loop<k::ContactFeatures<false, false, false>, Path>(state, sim);
  common_counters(state, sim);
  state.SetLabel(sc.name);
}
using Scalar = k::ScalarTag;
using Simd = k::SimdTag;

/// The contact kernel of the peer scene (viscous variant, SIMD) with each contact law: 0 linear,
/// 1 linear + rolling resistance, 2 Hertz-Mindlin, 3 Hertz-Mindlin + rolling (the scene's pair list
/// and state, the law's constants built for it by set_params).
void BM_compute_contact_forces_law(benchmark::State& state) {
  const Scene& sc = dem::bench::peer_scene(Damping::viscous);
  const auto gc = tbb::global_control(tbb::global_control::max_allowed_parallelism, 1);
  core::Simulation sim = *sc.sim;
  core::SimParams p = sim.params();
  const auto law = state.range(0);
  if (law >= 2) p.contact_law = core::ContactLawKind::hertz_mindlin, p.hertz_mindlin = {70e9, 0.3, 0.5};
  if (law % 2 == 1) p.rolling = {0.1, 0.3};
  sim.set_params(p);
  using F = k::ContactFeatures<true, true, false>;
  using RR = k::RollingResistance;
  if (law == 0) contact_loop<F, Simd, k::ContactLaw<k::LinearSpring>>(state, sim);
  else if (law == 1) contact_loop<F, Simd, k::ContactLaw<k::LinearSpring, RR>>(state, sim);
  else if (law == 2) contact_loop<F, Simd, k::ContactLaw<k::HertzMindlin>>(state, sim);
  else contact_loop<F, Simd, k::ContactLaw<k::HertzMindlin, RR>>(state, sim);
  common_counters(state, sim);
  state.SetLabel(std::string(core::contact_law_name(p.contact_law)) + (p.has_rolling() ? " + rolling" : ""));
}

// --- gather -------------------------------------------------------------------------------------------
void BM_gather_forces(benchmark::State& state) {
  const Scene& sc = scene_of(state);
  const auto gc = thread_cap(state);
  const core::Simulation& sim = *sc.sim;
  core::ParticleStore ps = sim.particles();  // private copy: gather writes the resultants
  const auto& prm = sim.params();
  // Field by field (robust to fields added to the view); no applied forces, as in the timed scenes.
  k::ResultantView out{};
  out.fx = ps.fx.data(), out.fy = ps.fy.data(), out.fz = ps.fz.data();
  out.tx = ps.tx.data(), out.ty = ps.ty.data(), out.tz = ps.tz.data();
  out.mass = ps.mass.data();
  out.gx = prm.gravity[0], out.gy = prm.gravity[1], out.gz = prm.gravity[2];
  const k::PairAdjacency adj = sim.pairs().adjacency();
  const k::PairForces pf = sim.pairs().forces();
  const k::WallAdjacency wadj = sim.wall_contacts().adjacency();
  for (auto _ : state) {
    k::for_each_block(ps.size(), prm.grain_particles, [&](k::BlockRange r) {
      if (prm.has_rotation) k::gather_forces<true>(r, adj, pf, wadj, out);
      else k::gather_forces<false>(r, adj, pf, wadj, out);
    });
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(ps.size()));
  common_counters(state, sim);
  state.SetLabel(sc.name);
}

// --- integrator ---------------------------------------------------------------------------------------
void BM_integrate(benchmark::State& state) {
  const Scene& sc = scene_of(state);
  const auto gc = thread_cap(state);
  const core::Simulation& sim = *sc.sim;
  core::ParticleStore ps = sim.particles();  // private copy: the integrator moves the particles
  const auto& prm = sim.params();
  k::IntegrateView iv{};  // field by field, as Simulation::step fills it
  iv.x = ps.x.data(), iv.y = ps.y.data(), iv.z = ps.z.data();
  iv.vx = ps.vx.data(), iv.vy = ps.vy.data(), iv.vz = ps.vz.data();
  iv.wx = ps.wx.data(), iv.wy = ps.wy.data(), iv.wz = ps.wz.data();
  iv.rot_x = ps.rot_x.data(), iv.rot_y = ps.rot_y.data(), iv.rot_z = ps.rot_z.data();
  iv.fx = ps.fx.data(), iv.fy = ps.fy.data(), iv.fz = ps.fz.data();
  iv.tx = ps.tx.data(), iv.ty = ps.ty.data(), iv.tz = ps.tz.data();
  iv.inv_m = ps.inv_mass.data(), iv.inv_i = ps.inv_inertia.data();
  iv.free_t = ps.free_t.data(), iv.free_r = ps.free_r.data();
  iv.x0 = ps.x0.data(), iv.y0 = ps.y0.data(), iv.z0 = ps.z0.data();
  iv.mass = ps.mass.data();
  iv.gx = prm.gravity[0], iv.gy = prm.gravity[1], iv.gz = prm.gravity[2];
  const Real dt = prm.dt, alpha = prm.local_damping;
  const auto combine = [](k::IntegrateStats a, const k::IntegrateStats& b) {
    return k::IntegrateStats{std::max(a.max_disp2, b.max_disp2), a.work_damping + b.work_damping, a.kinetic + b.kinetic,
                             a.work_body + b.work_body};
  };
  for (auto _ : state) {
    k::IntegrateStats st = k::reduce_blocks(
        ps.size(), prm.grain_particles, k::IntegrateStats{},
        [&](k::BlockRange r) {
          return prm.has_rotation ? k::integrate<true, false>(r, iv, dt, alpha)
                                  : k::integrate<false, false>(r, iv, dt, alpha);
        },
        combine);
    benchmark::DoNotOptimize(st);
    benchmark::ClobberMemory();
  }
  state.SetItemsProcessed(state.iterations() * static_cast<benchmark::IterationCount>(ps.size()));
  state.counters["particles"] = static_cast<double>(ps.size());
  state.SetLabel(sc.name);
}

// Scenes x threads. Real time: TBB worker threads do part of the work.
void args(benchmark::internal::Benchmark* b) {
  b->ArgNames({"scene", "threads"})->ArgsProduct({{0, 1}, {1, 2}})->UseRealTime()->Unit(benchmark::kMicrosecond);
}

BENCHMARK(BM_rebuild_neighbors)->Apply(args);
BENCHMARK_TEMPLATE(BM_compute_contact_forces, Scalar)->Apply(args);
BENCHMARK_TEMPLATE(BM_compute_contact_forces, Simd)->Apply(args);
BENCHMARK(BM_compute_contact_forces_law)
    ->ArgName("law")
    ->DenseRange(0, 3)
    ->UseRealTime()
    ->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_gather_forces)->Apply(args);
BENCHMARK(BM_integrate)->Apply(args);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::AddCustomContext("dem_simd_lanes", std::to_string(k::kBatch));
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
