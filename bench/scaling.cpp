// Scaling with problem size (issue 18 item 5): the step's time per particle-step and the memory per
// particle on a dense packing of about 1e4, 1e5 and 1e6 spheres, at 1 and 2 threads.
//
// The packing is perf_check's (no settling, so 1e6 spheres are ready in seconds): spheres of radius
// 1.485-1.5 mm on a jittered cubic lattice at 0.99 x 0.995 of the largest diameter, so every lattice
// neighbour overlaps (coordination 6), friction 0.5, local damping 0.7, six walls, dt = 1e-6 s (0.23
// of sqrt(m/k)). Memory per particle is the resident set's growth from before the scene is made to
// after its first steps (particles, neighbour list, contacts and their histories, cells), over N;
// the peak (VmHWM growth) includes the rebuild's temporaries.
//
// Usage: scaling [--sizes 22,46,100] (cube edges: 10,648 / 97,336 / 1,000,000 spheres)
// Not in CI (about a minute, ~2 GB at 1e6).
#include <tbb/global_control.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "dem/core/rng.hpp"
#include "dem/core/simulation.hpp"
#include "dem/kernels/simd.hpp"

namespace {
using dem::Real;
using clk = std::chrono::steady_clock;

/// A /proc/self/status field in bytes ("VmRSS", "VmHWM").
double status_bytes(const char* key) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind(key, 0) == 0) return 1024.0 * std::strtod(line.c_str() + std::strlen(key) + 1, nullptr);
  return 0;
}

std::unique_ptr<dem::core::Simulation> make_lattice(int edge) {
  dem::core::SimParams p;
  p.dt = 1e-6;
  p.skin = 2e-4;
  p.check_timestep = false;
  p.local_damping = 0.7;
  auto sim = std::make_unique<dem::core::Simulation>(p);
  const Real r = 1.5e-3, a = 2 * 0.99 * r * 0.995;
  std::vector<dem::core::ParticleSpec> specs;
  specs.reserve(static_cast<std::size_t>(edge) * edge * edge);
  for (int k = 0; k < edge; ++k)
    for (int j = 0; j < edge; ++j)
      for (int i = 0; i < edge; ++i) {
        dem::core::ParticleSpec s;
        const auto id = static_cast<std::uint64_t>((static_cast<std::int64_t>(k) * edge + j) * edge + i);
        s.x = a * (i + 0.5) + 1e-5 * (dem::core::uniform01(3, 1, id) - 0.5);
        s.y = a * (j + 0.5) + 1e-5 * (dem::core::uniform01(3, 2, id) - 0.5);
        s.z = a * (k + 0.5) + 1e-5 * (dem::core::uniform01(3, 3, id) - 0.5);
        s.radius = r * (1 - 0.01 * dem::core::uniform01(3, 4, id));
        s.density = 2650, s.k_n = 2e6, s.k_s = 2e6, s.mu = 0.5;
        specs.push_back(s);
      }
  sim->add_particles(specs);
  const Real l = a * edge;
  sim->add_plane({0, 0, 0}, {0, 0, 1}, 2e6, 2e6, 0.5, "floor");
  sim->add_plane({0, 0, l}, {0, 0, -1}, 2e6, 2e6, 0.5, "lid");
  sim->add_plane({0, 0, 0}, {1, 0, 0}, 2e6, 2e6, 0.5, "x0");
  sim->add_plane({l, 0, 0}, {-1, 0, 0}, 2e6, 2e6, 0.5, "x1");
  sim->add_plane({0, 0, 0}, {0, 1, 0}, 2e6, 2e6, 0.5, "y0");
  sim->add_plane({0, l, 0}, {0, -1, 0}, 2e6, 2e6, 0.5, "y1");
  return sim;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<int> edges = {22, 46, 100};
  for (int a = 1; a < argc; ++a) {
    const std::string s = argv[a];
    if (s == "--sizes" && a + 1 < argc) {
      edges.clear();
      std::stringstream ss(argv[++a]);
      for (std::string e; std::getline(ss, e, ',');) edges.push_back(std::max(4, std::atoi(e.c_str())));
    } else {
      std::fprintf(stderr, "usage: scaling [--sizes 22,46,100]\n");
      return 2;
    }
  }
  std::printf("# scaling: SIMD %s x%zu\n", dem::kernels::simd_arch_name(), dem::kernels::kBatch);
  std::printf(
      "| spheres | contacts | ns / particle-step, 1 thread | 2 threads | 2-thread speed-up | memory / particle (resident) "
      "| peak / particle | build s |\n|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const int edge : edges) {
    { std::ofstream("/proc/self/clear_refs") << "5"; }  // resets VmHWM to the current resident set
    const double rss0 = status_bytes("VmRSS"), hwm0 = status_bytes("VmHWM");
    const auto t0 = clk::now();
    auto sim = make_lattice(edge);
    sim->run(20);  // first rebuild, contacts formed
    const double build = std::chrono::duration<double>(clk::now() - t0).count();
    const double n = static_cast<double>(sim->particles().size());
    const double rss = status_bytes("VmRSS") - rss0, hwm = std::max(0.0, status_bytes("VmHWM") - hwm0);
    // about 2e7 particle-steps per measurement, at least 10 steps
    const auto steps = static_cast<std::uint64_t>(std::max(10.0, 2e7 / n));
    double ns[2] = {0, 0};
    for (int threads : {1, 2}) {
      tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(threads));
      sim->run(5);
      std::vector<double> t;
      for (int rep = 0; rep < 3; ++rep) {
        const auto s0 = clk::now();
        sim->run(steps);
        t.push_back(std::chrono::duration<double>(clk::now() - s0).count() / (static_cast<double>(steps) * n));
      }
      ns[threads - 1] = 1e9 * median(t);
    }
    std::printf("| %.0f | %zu | %.1f | %.1f | %.2f | %.0f B | %.0f B | %.1f |\n", n, sim->count_contacts(), ns[0],
                ns[1], ns[0] / ns[1], rss / n, std::max(rss, hwm) / n, build);
    std::fflush(stdout);
  }
  return 0;
}
