// Performance regression check (issue 18 item 6), run by .ci/run: times Simulation::step on a fixed
// scene and, in the same process and interleaved with it, two reference kernels (a memory-bound
// triad over arrays as large as the scene's, and a compute-bound chain of divisions and square
// roots). The figure checked is the step time over the reference time, a ratio that moves much less
// than the machine's speed does; it is compared with the baseline stored for this build's SIMD
// architecture in bench/baselines/perf_check.json and fails (exit 1) when it is more than 25 % worse.
//
// The scene needs no settling (so the check runs in a fresh clone in seconds): 20,000 spheres on a
// jittered cubic lattice at 0.995 of their smallest diameter (6 overlapping contacts each), radii
// uniform in [1.485, 1.5] mm, friction 0.5, local damping 0.7, between six walls, one thread.
//
// Usage: perf_check BASELINE_JSON [--update]   (--update writes this machine's ratio for this
// architecture into the file: do it on purpose, on an idle machine, and commit it with the reason.)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>
#include <tbb/global_control.h>
#include "dem/config.hpp"
#include "dem/core/rng.hpp"
#include "dem/core/simulation.hpp"
#include "dem/kernels/simd.hpp"

namespace {

using dem::Real;
using clk = std::chrono::steady_clock;

std::unique_ptr<dem::core::Simulation> make_scene() {
  dem::core::SimParams p;
  p.dt = 2e-7;
  p.skin = 2e-4;
  p.check_timestep = false;
  p.local_damping = 0.7;
  auto sim = std::make_unique<dem::core::Simulation>(p);
  const int nx = 27, ny = 27, nz = 28;              // 20,412 spheres
  const Real r = 1.5e-3, a = 2 * 0.99 * r * 0.995;  // every neighbour pair overlaps by 0.5-1.5 % of r
  std::vector<dem::core::ParticleSpec> specs;
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        dem::core::ParticleSpec s;
        const std::uint64_t id = static_cast<std::uint64_t>((k * ny + j) * nx + i);
        s.x = a * (i + 0.5) + 1e-5 * (dem::core::uniform01(3, 1, id) - 0.5);
        s.y = a * (j + 0.5) + 1e-5 * (dem::core::uniform01(3, 2, id) - 0.5);
        s.z = a * (k + 0.5) + 1e-5 * (dem::core::uniform01(3, 3, id) - 0.5);
        s.radius = r * (1 - 0.01 * dem::core::uniform01(3, 4, id));
        s.density = 2650, s.k_n = 2e6, s.k_s = 2e6, s.mu = 0.5;
        specs.push_back(s);
      }
  sim->add_particles(specs);
  const Real lx = a * nx, ly = a * ny, lz = a * nz;
  sim->add_plane({0, 0, 0}, {0, 0, 1}, 2e6, 2e6, 0.5, "floor");
  sim->add_plane({0, 0, lz}, {0, 0, -1}, 2e6, 2e6, 0.5, "lid");
  sim->add_plane({0, 0, 0}, {1, 0, 0}, 2e6, 2e6, 0.5, "x0");
  sim->add_plane({lx, 0, 0}, {-1, 0, 0}, 2e6, 2e6, 0.5, "x1");
  sim->add_plane({0, 0, 0}, {0, 1, 0}, 2e6, 2e6, 0.5, "y0");
  sim->add_plane({0, ly, 0}, {0, -1, 0}, 2e6, 2e6, 0.5, "y1");
  return sim;
}

/// Memory-bound reference: a triad over three arrays of the scene's size x 8 components.
double triad(std::vector<Real>& a, const std::vector<Real>& b, const std::vector<Real>& c, int reps) {
  const auto t0 = clk::now();
  for (int r = 0; r < reps; ++r)
    for (std::size_t i = 0; i < a.size(); ++i) a[i] = b[i] + 1.0001 * c[i] + a[i] * 1e-9;
  return std::chrono::duration<double>(clk::now() - t0).count();
}
/// Compute-bound reference: a dependent chain of sqrt and division (the contact kernel's expensive ops).
double chain(int n, Real& sink) {
  const auto t0 = clk::now();
  Real x = 1.2345;
  for (int i = 0; i < n; ++i) x = std::sqrt(x + 1.0) / (x + 0.5) + 0.75;
  sink += x;
  return std::chrono::duration<double>(clk::now() - t0).count();
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

std::string arch_key() {
  return std::string(DEM_SIMD_CHOICE) + ": " + dem::kernels::simd_arch_name() + " x" +
         std::to_string(dem::kernels::kBatch);
}

/// The CPU's model name (/proc/cpuinfo), "" if unknown.
std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      const auto c = line.find(':');
      std::string m = c == std::string::npos ? "" : line.substr(c + 1);
      while (!m.empty() && m.front() == ' ') m.erase(m.begin());
      std::replace(m.begin(), m.end(), '"', '\'');
      return m;
    }
  return "";
}

std::map<std::string, double> read_baselines(const std::string& path) {
  std::map<std::string, double> m;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {  // lines of the form   "arch": ratio,
    const auto q1 = line.find('"'), q2 = line.find('"', q1 + 1), colon = line.find(':', q2 + 1);
    if (q1 == std::string::npos || q2 == std::string::npos || colon == std::string::npos) continue;
    m[line.substr(q1 + 1, q2 - q1 - 1)] = std::strtod(line.c_str() + colon + 1, nullptr);
  }
  return m;
}

void write_baselines(const std::string& path, const std::map<std::string, double>& m) {
  std::ofstream out(path, std::ios::trunc);
  out << "{\n";
  std::size_t k = 0;
  for (const auto& [arch, ratio] : m) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.4f", ratio);
    out << "  \"" << arch << "\": " << buf << (++k < m.size() ? ",\n" : "\n");
  }
  out << "}\n";
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: perf_check BASELINE_JSON [--update]\n");
    return 2;
  }
  const std::string path = argv[1];
  const bool update = argc > 2 && std::string(argv[2]) == "--update";
  tbb::global_control gc(tbb::global_control::max_allowed_parallelism, 1);
  auto sim = make_scene();
  sim->run(200);  // warm-up: first rebuild, contacts formed
  const std::size_t n = sim->particles().size();
  std::vector<Real> a(8 * n, 1.0), b(8 * n, 2.0), c(8 * n, 3.0);
  Real sink = 0;
  std::vector<double> t_step, t_ref;
  const int steps = 40;
  for (int rep = 0; rep < 9; ++rep) {  // interleaved: reference, step, reference, step, ...
    const double r1 = triad(a, b, c, 4) + chain(400000, sink);
    const auto t0 = clk::now();
    sim->run(steps);
    const double ts = std::chrono::duration<double>(clk::now() - t0).count() / steps;
    t_step.push_back(ts);
    t_ref.push_back(r1);
  }
  const double ms = median(t_step), mr = median(t_ref), ratio = ms / mr;
  // Baselines per SIMD architecture and CPU model ("arch | cpu"): on the same CPU the check fails above
  // +25 %; on another CPU of the same architecture (arch only) above +50 %, since a different
  // microarchitecture moves the ratio by itself; with no baseline it reports and passes.
  const std::string arch = arch_key(), key = arch + " | " + cpu_model();
  std::printf(
      "perf_check: %zu particles, %zu contacts; step %.3f ms (median of 9 x %d steps), reference %.3f ms, "
      "ratio %.4f [%s]%s\n",
      n, sim->count_contacts(), 1e3 * ms, steps, 1e3 * mr, ratio, key.c_str(), sink == 0 ? " " : "");
  auto base = read_baselines(path);
  if (update) {
    base[key] = ratio;
    base[arch] = ratio;
    write_baselines(path, base);
    std::printf("perf_check: baseline for %s set to %.4f in %s\n", key.c_str(), ratio, path.c_str());
    return 0;
  }
  double limit = 0.25;
  auto it = base.find(key);
  if (it == base.end()) it = base.find(arch), limit = 0.5;
  if (it == base.end()) {
    std::printf("perf_check: no baseline for %s in %s: not checked (add one with --update on an idle machine)\n",
                arch.c_str(), path.c_str());
    return 0;
  }
  const double worse = ratio / it->second - 1;
  std::printf("perf_check: baseline %.4f (%s), now %.4f: %+.1f %% (fails above %+.0f %%)\n", it->second,
              it->first.c_str(), ratio, 100 * worse, 100 * limit);
  if (worse > limit) {
    std::printf("perf_check: FAILED: the step is %.0f %% slower against the reference kernels than the baseline\n",
                100 * worse);
    return 1;
  }
  return 0;
}
