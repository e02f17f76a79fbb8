// Where a step's time goes, against the machine's limits (issue 18 item 2).
//
// 1. The ceilings, measured here at 1 and 2 threads: an add/multiply-bound loop (12 independent
//    SIMD multiply-add chains per thread; the kernels' flops are mostly separate adds and multiplies,
//    so the compute ceiling used for the floors is half the FMA rate, "add/mul peak") and the
//    bandwidth of a STREAM triad whose three arrays together are as large as the scene's footprint
//    (so the ceiling is the cache level or DRAM the scene itself lives in).
// 2. Each phase of Simulation::step timed over `--steps` steps (Simulation::set_phase_timing) on the
//    peer scene (bench_scenes: ~20k spheres settled in a box) and on the reference triaxial scene
//    (7,250 bonded spheres in the 105 x 121 membrane at 1 MPa, as bm_membrane), at 1 and 2 threads.
// 3. Each phase's floating-point work and memory traffic per step from a cost model of its kernel
//    (per pair entry, wall entry, particle, bond: the counts in the kernels' "Cost" comments and the
//    arrays their views read and write; written out in kCosts below), the floor
//    max(flops / add-mul peak, bytes / triad bandwidth), and the measured time as a multiple of it.
//
// Usage: roofline [--steps N] [--scene peer|triax|both]    (docs/performance.md "Roofline")
// Not in CI (minutes: building the triaxial scene takes most of it).
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "bench_scenes.hpp"
#include "triax_scene.hpp"
#include "dem/core/bond_store.hpp"
#include "dem/core/scenes.hpp"
#include "dem/kernels/simd.hpp"
#include "dem/membrane/membrane.hpp"

namespace {
using namespace dem;
using clk = std::chrono::steady_clock;
using B = kernels::RealBatch;

double seconds_since(clk::time_point t0) { return std::chrono::duration<double>(clk::now() - t0).count(); }

// --- ceilings -------------------------------------------------------------------------------------

/// FMA rate [flop/s] over `threads` threads: 12 independent chains of acc = acc * a + b per thread.
double fma_rate(int threads) {
  const std::size_t iters = 20'000'000 / kernels::kBatch;
  std::vector<double> sink(static_cast<std::size_t>(threads), 0.0);
  tbb::task_arena arena(threads);
  const auto t0 = clk::now();
  arena.execute([&] {
    tbb::parallel_for(0, threads, [&](int t) {
      B acc[12];
      for (int k = 0; k < 12; ++k) acc[k] = B(1.0 + 1e-3 * k + t);
      const B a(0.999999), b(1e-7);
      for (std::size_t i = 0; i < iters; ++i)
        for (auto& x : acc) x = xsimd::fma(x, a, b);
      B s(0.0);
      for (const auto& x : acc) s += x;
      alignas(64) double l[kernels::kBatch];
      s.store_aligned(l);
      for (double v : l) sink[static_cast<std::size_t>(t)] += v;
    });
  });
  const double t = seconds_since(t0);
  if (sink[0] == 42) std::puts("");
  return 2.0 * 12 * static_cast<double>(kernels::kBatch) * static_cast<double>(iters) * threads / t;
}

/// Triad bandwidth [B/s] with three arrays of `bytes_total / 3` bytes (24 bytes per element counted,
/// as STREAM), split over `threads` threads, best of 5 repetitions after a warm-up.
double triad_bandwidth(int threads, double bytes_total) {
  const std::size_t n = std::max<std::size_t>(1 << 12, static_cast<std::size_t>(bytes_total / 24));
  std::vector<double> a(n, 1.0), b(n, 2.0), c(n, 3.0);
  tbb::task_arena arena(threads);
  double best = 1e30;
  const int reps = n < (1u << 20) ? 200 : 10;
  for (int rep = 0; rep < 6; ++rep) {
    const auto t0 = clk::now();
    arena.execute([&] {
      tbb::parallel_for(0, threads, [&](int t) {
        const std::size_t lo = n * static_cast<std::size_t>(t) / static_cast<std::size_t>(threads);
        const std::size_t hi = n * static_cast<std::size_t>(t + 1) / static_cast<std::size_t>(threads);
        for (int r = 0; r < reps; ++r)
          for (std::size_t i = lo; i < hi; ++i) a[i] = b[i] + 1.0001 * c[i];
      });
    });
    if (rep > 0) best = std::min(best, seconds_since(t0) / reps);
  }
  if (a[n / 2] == 42) std::puts("");
  return 24.0 * static_cast<double>(n) / best;
}

// --- the scenes -----------------------------------------------------------------------------------

using TriaxScene = bench::TriaxScene;

/// The reference triaxial scene of bm_membrane (bench/triax_scene.hpp; legacy_defaults(), the
/// membrane the roofline's numbers were measured with).
TriaxScene make_triax() { return bench::build_triax_scene(membrane::legacy_defaults()); }

// --- the cost model -------------------------------------------------------------------------------

/// Work of one step, per phase: flops and bytes moved (compulsory traffic: every array the phase reads
/// or writes once, at its size).
struct PhaseCost {
  double flops = 0, bytes = 0;
};

struct Counts {
  double n = 0, pairs = 0, walls = 0, parallel_bonds = 0, ring_bonds = 0, membrane_balls = 0;
};

// Per pair entry (linear law, rotation): ~150 flops + 4 sqrt + a sincos (~25) (contact_forces.hpp);
// streams i, j (8 B), 3 law constants (24), shear and normal history read + write (96), force,
// two moments and the overlap written (80); the bodies' 10 arrays are read once (80 B per particle).
constexpr double kPairFlops = 180, kPairBytes = 208, kBodyBytes = 80;
// Per wall entry: the same law, scalar, plus the closest point (~30 flops); the same streams.
constexpr double kWallFlops = 210, kWallBytes = 208;
// Gather: per pair entry its force and two moments read once (72 B) and two adjacency indices (8 B),
// 18 adds; per wall entry force + moment (48) and an index (4), 6 adds; per particle 6 results
// written, mass and 6 applied forces read (104 B), ~10 flops.
constexpr double kGatherPairBytes = 80, kGatherWallBytes = 52, kGatherParticleBytes = 104;
constexpr double kGatherPairFlops = 18, kGatherWallFlops = 6, kGatherParticleFlops = 10;
// Sums: per wall entry force, overlap and a constant read (40 B), ~8 flops.
constexpr double kSumsWallBytes = 40, kSumsWallFlops = 8;
// Integrate: per particle 25 arrays read and 12 written (296 B), ~70 flops.
constexpr double kIntegrateBytes = 296, kIntegrateFlops = 70;
// Parallel bond (bond_forces.hpp): ~250 flops + 2-3 sqrt + 1-2 sincos (~300 in all); its state
// (forces, moments, normal, rest data: ~24 doubles read, 12 written) and two indices: 300 B.
constexpr double kParallelFlops = 300, kParallelBytes = 300;
// Membrane: per ring bond ~120 flops + 3 sqrt (~130), its slot state read and written (~160 B);
// per membrane ball the row reductions (~40 flops + 3 sqrt, ~50) and ~10 arrays (80 B).
constexpr double kRingFlops = 130, kRingBytes = 160, kBallFlops = 50, kBallBytes = 80;

struct Phase {
  const char* name;
  double seconds;  // per step
  PhaseCost cost;
};

std::vector<Phase> phases(const core::Simulation::PhaseTimes& t, double membrane_seconds, const Counts& c) {
  const double s = static_cast<double>(std::max<std::uint64_t>(t.steps, 1));
  std::vector<Phase> p;
  p.push_back({"neighbour rebuild (amortised)", t.rebuild / s, {}});
  p.push_back({"sphere contacts", t.contacts / s, {kPairFlops * c.pairs, kPairBytes * c.pairs + kBodyBytes * c.n}});
  p.push_back({"wall contacts", t.walls / s, {kWallFlops * c.walls, kWallBytes * c.walls}});
  if (c.parallel_bonds > 0 || c.ring_bonds > 0) {
    p.push_back({"parallel bonds",
                 (t.modules - membrane_seconds) / s,
                 {kParallelFlops * c.parallel_bonds, kParallelBytes * c.parallel_bonds}});
    p.push_back({"membrane (update + ring bonds)",
                 membrane_seconds / s,
                 {kRingFlops * c.ring_bonds + kBallFlops * c.membrane_balls,
                  kRingBytes * c.ring_bonds + kBallBytes * c.membrane_balls}});
  }
  p.push_back({"gather",
               t.gather / s,
               {kGatherPairFlops * c.pairs + kGatherWallFlops * c.walls + kGatherParticleFlops * c.n,
                kGatherPairBytes * c.pairs + kGatherWallBytes * c.walls + kGatherParticleBytes * c.n}});
  p.push_back({"wall sums + energy", t.sums / s, {kSumsWallFlops * c.walls, kSumsWallBytes * c.walls}});
  p.push_back({"integration + walls", t.integrate / s, {kIntegrateFlops * c.n, kIntegrateBytes * c.n}});
  return p;
}

struct Ceilings {
  double flops, bw;  // add/mul peak [flop/s], triad bandwidth at the footprint [B/s]
};

void report(const char* scene, int threads, const std::vector<Phase>& ph, const Ceilings& ce, double total) {
  std::printf("\n%s, %d thread%s: step %.3f ms; ceilings: add/mul peak %.1f Gflop/s, triad %.1f GB/s\n", scene, threads,
              threads > 1 ? "s" : "", 1e3 * total, 1e-9 * ce.flops, 1e-9 * ce.bw);
  std::printf("| phase | ms/step | share | model Mflop | model MB | Gflop/s | GB/s | floor ms | x floor |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Phase& p : ph) {
    const double floor = std::max(p.cost.flops / ce.flops, p.cost.bytes / ce.bw);
    if (p.cost.bytes > 0)
      std::printf("| %s | %.3f | %.1f %% | %.2f | %.2f | %.2f | %.1f | %.3f | %.1f |\n", p.name, 1e3 * p.seconds,
                  100 * p.seconds / total, 1e-6 * p.cost.flops, 1e-6 * p.cost.bytes, 1e-9 * p.cost.flops / p.seconds,
                  1e-9 * p.cost.bytes / p.seconds, 1e3 * floor, p.seconds / floor);
    else std::printf("| %s | %.3f | %.1f %% | | | | | | |\n", p.name, 1e3 * p.seconds, 100 * p.seconds / total);
  }
  double fl = 0, by = 0;
  for (const Phase& p : ph) fl += p.cost.flops, by += p.cost.bytes;
  const double floor = std::max(fl / ce.flops, by / ce.bw);
  std::printf("| **step** | %.3f | 100 %% | %.2f | %.2f | %.2f | %.1f | %.3f | %.1f |\n", 1e3 * total, 1e-6 * fl,
              1e-6 * by, 1e-9 * fl / total, 1e-9 * by / total, 1e3 * floor, total / floor);
}

/// Times `steps` steps with phase timing at `threads` threads; returns the phases and the step time.
std::vector<Phase> time_phases(core::Simulation& sim, const membrane::Membrane* mem, const Counts& c, int threads,
                               int steps, double& total) {
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
  sim.run(50);  // the thread count's first steps (arena start-up) untimed
  sim.reset_phase_times();
  sim.set_phase_timing(true);
  const double m0 = mem ? mem->own_seconds() : 0.0;
  const auto t0 = clk::now();
  sim.run(static_cast<std::uint64_t>(steps));
  total = seconds_since(t0) / steps;
  sim.set_phase_timing(false);
  return phases(sim.phase_times(), mem ? mem->own_seconds() - m0 : 0.0, c);
}

Counts counts(const core::Simulation& sim, const core::BondStore* bonds, const membrane::Membrane* mem) {
  Counts c;
  c.n = static_cast<double>(sim.particles().size());
  c.pairs = static_cast<double>(sim.pairs().size());
  c.walls = static_cast<double>(sim.wall_contacts().size());
  if (bonds) c.parallel_bonds = static_cast<double>(bonds->size());
  if (mem) c.ring_bonds = static_cast<double>(mem->ring_bonds().size()), c.membrane_balls = double(mem->n_balls());
  return c;
}

double footprint(const Counts& c) {  // bytes the step touches once (the model's total)
  return kPairBytes * c.pairs + kBodyBytes * c.n + kWallBytes * c.walls + kGatherPairBytes * c.pairs +
         kIntegrateBytes * c.n + kParallelBytes * c.parallel_bonds + kRingBytes * c.ring_bonds +
         kBallBytes * c.membrane_balls;
}

void run_scene(const char* name, core::Simulation& sim, const core::BondStore* bonds, const membrane::Membrane* mem,
               int steps) {
  const Counts c = counts(sim, bonds, mem);
  std::printf("\n## %s: %.0f particles, %.0f pair entries, %.0f wall entries, %.0f parallel bonds, %.0f ring bonds\n",
              name, c.n, c.pairs, c.walls, c.parallel_bonds, c.ring_bonds);
  double t1 = 0, t2 = 0;
  std::vector<Phase> p1, p2;
  Ceilings c1{}, c2{};
  for (int threads : {1, 2}) {
    Ceilings ce{0.5 * fma_rate(threads), triad_bandwidth(threads, footprint(c))};
    double total = 0;
    auto ph = time_phases(sim, mem, c, threads, steps, total);
    report(name, threads, ph, ce, total);
    if (threads == 1) t1 = total, p1 = ph, c1 = ce;
    else t2 = total, p2 = ph, c2 = ce;
  }
  std::printf("\nparallel efficiency at 2 threads, T1 / (2 T2): step %.0f %%", 100 * t1 / (2 * t2));
  for (std::size_t k = 0; k < p1.size(); ++k)
    if (p2[k].seconds > 0) std::printf("; %s %.0f %%", p1[k].name, 100 * p1[k].seconds / (2 * p2[k].seconds));
  std::printf("\nceiling scaling 1 -> 2 threads: add/mul %.2fx, triad %.2fx\n", c2.flops / c1.flops, c2.bw / c1.bw);
}

}  // namespace

int main(int argc, char** argv) {
  int steps = 400;
  std::string which = "both";
  for (int a = 1; a < argc; ++a) {
    const std::string s = argv[a];
    if (s == "--steps" && a + 1 < argc) steps = std::max(10, std::atoi(argv[++a]));
    else if (s == "--scene" && a + 1 < argc) which = argv[++a];
    else {
      std::fprintf(stderr, "usage: roofline [--steps N] [--scene peer|triax|both]\n");
      return 2;
    }
  }
  std::printf("# roofline: SIMD %s x%zu, %d steps per measurement\n", kernels::simd_arch_name(), kernels::kBatch,
              steps);
  if (which == "peer" || which == "both") {
    auto& sc = bench::peer_scene(bench::Damping::viscous);
    run_scene("peer scene (viscous)", *sc.sim, nullptr, nullptr, steps);
  }
  if (which == "triax" || which == "both") {
    TriaxScene t = make_triax();
    run_scene("reference triaxial scene", *t.sim, t.bonds.get(), t.mem.get(), steps);
  }
  return 0;
}
