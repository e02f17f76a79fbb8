// Performance regression check (issue 18 item 6), run by .ci/run: times Simulation::step on a fixed
// scene and, in the same process and interleaved with it, two reference kernels (a memory-bound
// triad over arrays as large as the scene's, and a SIMD pair kernel shaped like the contact kernel:
// gathers, square root, division). The figure checked is the step time over the reference time, a ratio that moves much
// less than the machine's speed does; it is compared with the baseline stored for this build's SIMD architecture in
// bench/baselines/perf_check.json and fails (exit 1) when it is more than 25 % worse.
//
// The scene needs no settling (so the check runs in a fresh clone in seconds): 20,000 spheres on a
// jittered cubic lattice at 0.995 of their smallest diameter (6 overlapping contacts each), radii
// uniform in [1.485, 1.5] mm, friction 0.5, local damping 0.7, between six walls, one thread.
//
// Usage: perf_check BASELINE_JSON [--update]   (--update writes this machine's ratio for this
// architecture into the file: do it on purpose, on an idle machine, and commit it with the reason.)
#include <algorithm>
#include <array>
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
/// Throughput- and cache-bound reference shaped like the contact kernel: over a fixed pair list (each
/// sphere with its +x, +y, +z lattice neighbours, as many pairs as the scene has contacts), gather both
/// spheres' positions, radii, velocities and spins in SIMD batches (20 gathers), take the distance
/// (sqrt), the overlap and the force over the distance (division), read and write 6 history arrays and
/// write 10 outputs per pair: the contact kernel's memory traffic (~10 MB, the step's order), so that
/// a neighbour that takes the shared cache or memory bandwidth slows both alike. Independent lanes, like the step, so
/// it slows as the step does when the core's SIMD units are shared (a busy SMT sibling on a VM); a dependent latency
/// chain does not, and made the ratio swing by 60 % between the two vCPUs of one machine.
struct PairRef {
  std::vector<dem::Index> i, j;
  dem::core::AlignedVector<Real> x, y, z, r, vx, vy, vz, wx, wy, wz;  // bodies (10 arrays gathered, as the step)
  std::array<dem::core::AlignedVector<Real>, 6> hist;                 // per pair, read and written (shear, normal)
  std::array<dem::core::AlignedVector<Real>, 10> out;                 // per pair, written (force, 2 moments, overlap)
};
PairRef make_pair_ref(const dem::core::Simulation& sim, int nx, int ny, int nz) {
  PairRef p;
  const auto& ps = sim.particles();
  const std::size_t n = ps.size();
  p.x.assign(ps.x.begin(), ps.x.begin() + n), p.y.assign(ps.y.begin(), ps.y.begin() + n);
  p.z.assign(ps.z.begin(), ps.z.begin() + n), p.r.assign(ps.radius.begin(), ps.radius.begin() + n);
  for (auto* v : {&p.vx, &p.vy, &p.vz, &p.wx, &p.wy, &p.wz}) v->assign(n, 1e-3);
  auto id = [&](int a, int b, int c) { return ps.index_of(static_cast<dem::Index>((c * ny + b) * nx + a)); };
  for (int c = 0; c < nz; ++c)
    for (int b = 0; b < ny; ++b)
      for (int a = 0; a < nx; ++a) {
        if (a + 1 < nx) p.i.push_back(id(a, b, c)), p.j.push_back(id(a + 1, b, c));
        if (b + 1 < ny) p.i.push_back(id(a, b, c)), p.j.push_back(id(a, b + 1, c));
        if (c + 1 < nz) p.i.push_back(id(a, b, c)), p.j.push_back(id(a, b, c + 1));
      }
  const std::size_t m = p.i.size() / dem::kernels::kBatch * dem::kernels::kBatch;
  p.i.resize(m), p.j.resize(m);
  for (auto& v : p.hist) v.assign(m, 1e-3);
  for (auto& v : p.out) v.assign(m, 0);
  return p;
}
double pair_kernel(PairRef& p, int reps) {
  using B = dem::kernels::RealBatch;
  namespace k = dem::kernels;
  const auto t0 = clk::now();
  for (int rep = 0; rep < reps; ++rep)
    for (std::size_t c = 0; c < p.i.size(); c += k::kBatch) {
      const auto ii = k::load_index<B>(&p.i[c]), jj = k::load_index<B>(&p.j[c]);
      const B dx = k::gather<B>(p.x.data(), jj) - k::gather<B>(p.x.data(), ii);
      const B dy = k::gather<B>(p.y.data(), jj) - k::gather<B>(p.y.data(), ii);
      const B dz = k::gather<B>(p.z.data(), jj) - k::gather<B>(p.z.data(), ii);
      const B d = k::vsqrt(dx * dx + dy * dy + dz * dz);
      const B f = B(2e6) * (k::gather<B>(p.r.data(), ii) + k::gather<B>(p.r.data(), jj) - d) / d;
      // relative velocity and spin (6 more gathers each side), mixed into the history as the law does
      const B rvx = k::gather<B>(p.vx.data(), jj) - k::gather<B>(p.vx.data(), ii);
      const B rvy = k::gather<B>(p.vy.data(), jj) - k::gather<B>(p.vy.data(), ii);
      const B rvz = k::gather<B>(p.vz.data(), jj) - k::gather<B>(p.vz.data(), ii);
      const B rw = k::gather<B>(p.wx.data(), jj) + k::gather<B>(p.wx.data(), ii) + k::gather<B>(p.wy.data(), jj) +
                   k::gather<B>(p.wy.data(), ii) + k::gather<B>(p.wz.data(), jj) + k::gather<B>(p.wz.data(), ii);
      const B rv[3] = {rvx, rvy, rvz};
      B h[6];
      for (int q = 0; q < 6; ++q) h[q] = k::load<B>(&p.hist[q][c]) * B(0.999999) + rv[q % 3] * B(1e-9) + rw * B(1e-12);
      for (int q = 0; q < 6; ++q) k::store(&p.hist[q][c], h[q]);
      const B o[10] = {f * dx + h[0], f * dy + h[1], f * dz + h[2], h[3] * dz, h[4] * dx,
                       h[5] * dy,     h[3] * dy,     h[4] * dz,     h[5] * dx, d};
      for (int q = 0; q < 10; ++q) k::store(&p.out[q][c], o[q]);
    }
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

struct Measurement {
  double step, ref, triad, pair, ratio;  // medians [s]; ratio = median of the per-repetition ratios
};

/// Fifteen repetitions of (triad, pair kernel, 40 steps), each step time over the reference time just
/// before it: a host disturbance that lasts a few milliseconds moves one pair, not the median.
Measurement measure(dem::core::Simulation& sim, std::vector<Real>& a, const std::vector<Real>& b,
                    const std::vector<Real>& c, PairRef& pr) {
  std::vector<double> t_step, t_ref, t_triad, t_pair, ratio;
  const int steps = 40;
  for (int rep = 0; rep < 15; ++rep) {
    const double r_triad = triad(a, b, c, 4), r_pair = pair_kernel(pr, 8);
    const auto t0 = clk::now();
    sim.run(steps);
    const double ts = std::chrono::duration<double>(clk::now() - t0).count() / steps;
    t_step.push_back(ts), t_ref.push_back(r_triad + r_pair), t_triad.push_back(r_triad), t_pair.push_back(r_pair);
    ratio.push_back(ts / (r_triad + r_pair));
  }
  return {median(t_step), median(t_ref), median(t_triad), median(t_pair), median(ratio)};
}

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
  PairRef pr = make_pair_ref(*sim, 27, 27, 28);
  // Baselines per SIMD architecture and CPU model ("arch | cpu"): on the same CPU the check fails above
  // +25 %; on another CPU of the same architecture (arch only) above +50 %, since a different
  // microarchitecture moves the ratio by itself; with no baseline it reports and passes.
  const std::string arch = arch_key(), key = arch + " | " + cpu_model();
  auto base = read_baselines(path);
  double limit = 0.25;
  auto it = base.find(key);
  if (it == base.end()) it = base.find(arch), limit = 0.5;
  // Up to three measurements (about 2 s each); the check fails only if every one is over the limit. A
  // real slowdown of the step is in all three; a neighbour on the VM's host that takes the core's
  // SIMD units or cache for a second or two is not (measured: 0.209-0.217 on either vCPU of an idle
  // 2-vCPU VM, 0.208-0.219 with a compiler or a 1e6-sphere run on the other vCPU).
  for (int attempt = 1; attempt <= 3; ++attempt) {
    const Measurement m = measure(*sim, a, b, c, pr);
    std::printf(
        "perf_check: %zu particles, %zu contacts; step %.3f ms (median of 15 x 40 steps), reference %.3f ms "
        "(triad %.3f + pair kernel %.3f), ratio %.4f [%s]\n",
        n, sim->count_contacts(), 1e3 * m.step, 1e3 * m.ref, 1e3 * m.triad, 1e3 * m.pair, m.ratio, key.c_str());
    if (update) {
      base[key] = m.ratio;
      base[arch] = m.ratio;
      write_baselines(path, base);
      std::printf("perf_check: baseline for %s set to %.4f in %s\n", key.c_str(), m.ratio, path.c_str());
      return 0;
    }
    if (it == base.end()) {
      std::printf("perf_check: no baseline for %s in %s: not checked (add one with --update on an idle machine)\n",
                  arch.c_str(), path.c_str());
      return 0;
    }
    const double worse = m.ratio / it->second - 1;
    std::printf("perf_check: baseline %.4f (%s), now %.4f: %+.1f %% (fails above %+.0f %%)\n", it->second,
                it->first.c_str(), m.ratio, 100 * worse, 100 * limit);
    if (worse <= limit) return 0;
    std::printf("perf_check: measurement %d of 3 over the limit%s\n", attempt, attempt < 3 ? "; measuring again" : "");
  }
  std::printf(
      "perf_check: FAILED: the step is slower against the reference kernels than the baseline in all 3 "
      "measurements\n");
  return 1;
}
