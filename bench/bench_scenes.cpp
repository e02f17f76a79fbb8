// Benchmark scene builders: lattice -> frictionless settling (cached) -> timed-phase Simulation.
#include "bench_scenes.hpp"
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <initializer_list>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>
#include "dem/core/rng.hpp"
#include "dem/core/scenes.hpp"

#ifndef DEM_BENCH_CACHE_DIR
#define DEM_BENCH_CACHE_DIR "."
#endif

namespace dem::bench {

namespace core = dem::core;

const char* to_string(Damping d) noexcept {
  switch (d) {
    case Damping::viscous: return "viscous";
    case Damping::local: return "local";
    case Damping::pfc: return "pfc";
  }
  return "?";
}

namespace {

using Clock = std::chrono::steady_clock;
double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

// --- common material and settings ---------------------------------------------------------------
constexpr Real kDensity = 2650;
constexpr Real kBallK = 2e6;  // per ball; series rule gives 1e6 N/m per ball-ball contact
constexpr Real kWallK = 2e6;  // per wall; series rule gives 1e6 N/m per ball-wall contact
constexpr Real kMu = 0.5;     // timed phase (settling is frictionless, as the peers' preparation)
constexpr Real kGravity = 1000;
constexpr Real kSkin = 3e-4;
constexpr Real kBetaN = 0.47;  // LAMMPS gamma_n = 2e5 1/s x m_eff is ~0.47 of critical for a mean pair
constexpr std::uint64_t kWarmupSteps = 2000;

// Peer scene geometry.
constexpr std::size_t kPeerN = 15000;
constexpr Real kPeerDmin = 2.5e-3, kPeerDmax = 3.75e-3, kPeerL = 0.06, kPeerDt = 1e-6;
constexpr Real kPeerGap = 1.05;
constexpr std::uint64_t kPeerSeed = 12345;

// Mixed scene geometry. The 1.33 mm spheres are light (3.3e-6 kg): with 1e6 N/m contacts the engine's
// nominal critical timestep is ~4.7e-7 s, so this scene runs at dt = 4e-7 s.
constexpr std::size_t kMixLarge = 10000, kMixSmall = 5000;
constexpr Real kMixDmin = 2e-3, kMixDmax = 4e-3, kMixDsmall = 1.33e-3, kMixR = 0.035, kMixDt = 4e-7;
constexpr Real kMixGap = 1.05;
constexpr std::uint64_t kMixSeed = 777;

// Settling, frictionless, in two stages (checked every kSettleChunk steps):
//  1. fall: Galilean-invariant normal dashpots (beta_n = 0.47, no local damping), as the LAMMPS
//     preparation, for kFallTime of simulated time. Local damping is avoided here: it damps absolute velocities, so
//     every collision in flight stops the fall of both spheres and a loose lattice then descends at
//     ~1.5 m/s (measured: >150k steps to settle with local damping 0.7 throughout).
//  2. quench: local damping 0.7, no dashpots, until KE < kKeTol * M |g| d_mean (at least
//     kQuenchMinTime, at most kQuenchMaxTime of simulated time).
constexpr Real kSettleDamping = 0.7;
constexpr Real kKeTol = 1e-5;
constexpr std::uint64_t kSettleChunk = 1000;
constexpr Real kFallTime = 0.03, kQuenchMinTime = 0.005, kQuenchMaxTime = 0.1;  // [s] simulated
// Seeded random initial velocities (uniform in +-kShake per component). lattice_spheres jitters only
// x and y (+-2.5% of the spacing) and stacks spheres vertically; the random velocities break the
// vertical columns in flight.
constexpr Real kShake = 0.5;
constexpr std::uint64_t kShakeSeed = 4242;

core::ParticleSpec material(Real mu) {
  core::ParticleSpec m;
  m.density = kDensity;
  m.k_n = m.k_s = kBallK;
  m.mu = mu;
  return m;
}

void add_peer_walls(core::Simulation& sim, Real mu) {
  sim.add_plane({0, 0, 0}, {0, 0, 1}, kWallK, kWallK, mu, "floor");
  sim.add_plane({0, 0, 0}, {1, 0, 0}, kWallK, kWallK, mu, "x0");
  sim.add_plane({kPeerL, 0, 0}, {-1, 0, 0}, kWallK, kWallK, mu, "x1");
  sim.add_plane({0, 0, 0}, {0, 1, 0}, kWallK, kWallK, mu, "y0");
  sim.add_plane({0, kPeerL, 0}, {0, -1, 0}, kWallK, kWallK, mu, "y1");
}

void add_mixed_walls(core::Simulation& sim, Real mu) {
  sim.add_disc({0, 0, 0}, {0, 0, 1}, kMixR, kWallK, kWallK, mu, "platen");
  sim.add_cylinder({0, 0, 0}, {0, 0, 1}, kMixR, kWallK, kWallK, mu, "cylinder");
}

// --- packing cache ---------------------------------------------------------------------------------
constexpr char kMagic[8] = {'T', 'X', 'D', 'E', 'M', 'P', 'K', '1'};

std::uint64_t fnv1a(const std::string& s) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (unsigned char c : s) h = (h ^ c) * 0x100000001b3ull;
  return h;
}

std::string cache_path(const char* file) {
  const char* dir = std::getenv("DEM_BENCH_CACHE_DIR");
  return std::string(dir && *dir ? dir : DEM_BENCH_CACHE_DIR) + "/" + file;
}

struct Header {
  char magic[8];
  std::uint64_t key, n, settle_steps;
  double settle_seconds;
};

std::optional<Packing> load_packing(const std::string& path, std::uint64_t key) {
  const char* regen = std::getenv("DEM_BENCH_REGEN");
  if (regen && *regen && std::strcmp(regen, "0") != 0) return std::nullopt;
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  Header h{};
  in.read(reinterpret_cast<char*>(&h), sizeof h);
  if (!in || std::memcmp(h.magic, kMagic, sizeof kMagic) != 0 || h.key != key || h.n == 0 || h.n > (1u << 26))
    return std::nullopt;
  std::vector<Real> buf(4 * h.n);
  in.read(reinterpret_cast<char*>(buf.data()), static_cast<std::streamsize>(buf.size() * sizeof(Real)));
  if (!in) return std::nullopt;
  Packing p;
  for (std::size_t i = 0; i < h.n; ++i) {
    p.x.push_back(buf[4 * i]), p.y.push_back(buf[4 * i + 1]), p.z.push_back(buf[4 * i + 2]);
    p.r.push_back(buf[4 * i + 3]);
  }
  p.settle_steps = h.settle_steps;
  p.settle_seconds = h.settle_seconds;
  p.from_cache = true;
  p.path = path;
  return p;
}

void save_packing(const std::string& path, std::uint64_t key, const Packing& p) {
  // Write to a temporary and rename, so a concurrent reader never sees a partial file.
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      std::fprintf(stderr, "[bench] warning: cannot write packing cache %s\n", tmp.c_str());
      return;
    }
    Header h{};
    std::memcpy(h.magic, kMagic, sizeof kMagic);
    h.key = key, h.n = p.size(), h.settle_steps = p.settle_steps, h.settle_seconds = p.settle_seconds;
    out.write(reinterpret_cast<const char*>(&h), sizeof h);
    std::vector<Real> buf;
    buf.reserve(4 * p.size());
    for (std::size_t i = 0; i < p.size(); ++i) buf.insert(buf.end(), {p.x[i], p.y[i], p.z[i], p.r[i]});
    out.write(reinterpret_cast<const char*>(buf.data()), static_cast<std::streamsize>(buf.size() * sizeof(Real)));
    if (!out) {
      std::fprintf(stderr, "[bench] warning: failed writing %s\n", tmp.c_str());
      return;
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0)
    std::fprintf(stderr, "[bench] warning: cannot rename %s to %s\n", tmp.c_str(), path.c_str());
}

// --- settling -------------------------------------------------------------------------------------
Real top_z(const core::ParticleStore& ps) {
  Real t = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) t = std::max(t, ps.z[i] + ps.radius[i]);
  return t;
}

void shake(core::ParticleStore& ps) {
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const std::uint64_t id = ps.id[i];
    ps.vx[i] = kShake * (2 * core::uniform01(kShakeSeed, 1, id) - 1);
    ps.vy[i] = kShake * (2 * core::uniform01(kShakeSeed, 2, id) - 1);
    ps.vz[i] = kShake * (2 * core::uniform01(kShakeSeed, 3, id) - 1);
  }
}

/// Runs the settling loop; returns the packing in store order. Verifies the timestep against the
/// engine's critical estimate along the way (check_timestep is off; the check is done here).
Packing settle(core::Simulation& sim, const char* name) {
  const core::ParticleStore& ps = sim.particles();
  Real total_mass = 0, sum_d = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) total_mass += ps.mass[i], sum_d += 2 * ps.radius[i];
  const Real d_mean = sum_d / static_cast<Real>(ps.size());
  const Real ke_tol = kKeTol * total_mass * kGravity * d_mean;
  const Real dt = sim.params().dt;
  std::fprintf(stderr, "[bench] settling %s: N=%zu, dt=%g s, nominal critical dt (6 contacts)=%.3g s, KE tol=%.3g J\n",
               name, ps.size(), dt, sim.nominal_timestep(6), ke_tol);
  const auto t0 = Clock::now();
  Real crit_min = std::numeric_limits<Real>::infinity();
  Real ke = 0;
  std::uint64_t steps = 0;
  auto run_chunk = [&](const char* stage) {
    sim.run(kSettleChunk);
    steps += kSettleChunk;
    ke = kinetic_energy(ps);
    if (!std::isfinite(ke)) throw core::NumericalError(std::string("bench settling ") + name + ": KE not finite");
    if (steps % 5000 == 0) {
      const Real crit = sim.critical_timestep();
      crit_min = std::min(crit_min, crit);
      if (steps % 10000 == 0)
        std::fprintf(stderr,
                     "[bench]   %s step %6llu  t=%6.1fs  KE=%.3e J  top=%.4f m  contacts=%zu  rebuilds=%llu  "
                     "crit_dt=%.3g\n",
                     stage, static_cast<unsigned long long>(steps), seconds_since(t0), ke, top_z(ps),
                     sim.count_contacts(), static_cast<unsigned long long>(sim.n_rebuilds()), crit);
    }
  };
  core::SimParams prm = sim.params();
  prm.local_damping = 0, prm.has_viscous = true, prm.beta_n = kBetaN, prm.beta_s = 0;
  sim.set_params(prm);
  const auto steps_for = [&](Real t) { return static_cast<std::uint64_t>(std::llround(t / sim.params().dt)); };
  while (steps < steps_for(kFallTime)) run_chunk("fall  ");
  prm.local_damping = kSettleDamping, prm.has_viscous = false, prm.beta_n = 0;
  sim.set_params(prm);
  const std::uint64_t quench0 = steps;
  while (steps - quench0 < steps_for(kQuenchMaxTime)) {
    run_chunk("quench");
    if (steps - quench0 >= steps_for(kQuenchMinTime) && ke < ke_tol) break;
  }
  const Real crit = sim.critical_timestep();
  crit_min = std::min(crit_min, crit);
  Packing p;
  p.settle_steps = steps;
  p.settle_seconds = seconds_since(t0);
  for (std::size_t i = 0; i < ps.size(); ++i) {
    p.x.push_back(ps.x[i]), p.y.push_back(ps.y[i]), p.z.push_back(ps.z[i]);
    p.r.push_back(ps.radius[i]);
  }
  std::fprintf(stderr,
               "[bench] settled %s in %llu steps, %.1f s wall (KE=%.3e J, tol %.3e%s); top z=%.4f m; "
               "critical dt estimate: final %.3g s, min sampled %.3g s (dt=%g s%s)\n",
               name, static_cast<unsigned long long>(steps), p.settle_seconds, ke, ke_tol,
               ke < ke_tol ? "" : ", NOT REACHED", top_z(ps), crit, crit_min, dt,
               dt < crit_min ? ", OK" : ", WARNING: dt above the estimate");
  return p;
}

/// Cache key text: every parameter that shapes the packing (settling lengths in steps of `dt`).
std::string describe(const char* scene, Real dt, std::initializer_list<double> values) {
  const auto steps = [&](Real t) { return std::llround(t / dt); };
  std::ostringstream os;
  os.precision(17);
  os << scene << "|v2|kd=" << kSettleDamping << "|ketol=" << kKeTol << "|fall=" << steps(kFallTime)
     << "|qmin=" << steps(kQuenchMinTime) << "|qmax=" << steps(kQuenchMaxTime) << "|beta=" << kBetaN
     << "|chunk=" << kSettleChunk << "|rho=" << kDensity << "|kb=" << kBallK << "|kw=" << kWallK << "|g=" << kGravity
     << "|skin=" << kSkin << "|shake=" << kShake << "|shakeseed=" << kShakeSeed;
  for (double v : values) os << '|' << v;
  return os.str();
}

// --- peer packing -------------------------------------------------------------------------------
const Packing& peer_packing() {
  static std::optional<Packing> cached;
  if (cached) return *cached;
  const std::uint64_t key = fnv1a(describe(
      "peer", kPeerDt,
      {static_cast<double>(kPeerN), kPeerDmin, kPeerDmax, kPeerL, kPeerDt, kPeerGap, static_cast<double>(kPeerSeed)}));
  const std::string path = cache_path("peer_packing.bin");
  if (auto p = load_packing(path, key)) {
    std::fprintf(stderr, "[bench] peer packing loaded from %s (settled in %llu steps, %.1f s)\n", path.c_str(),
                 static_cast<unsigned long long>(p->settle_steps), p->settle_seconds);
    cached = std::move(p);
    return *cached;
  }
  const auto specs = core::lattice_spheres(kPeerN, kPeerDmin, kPeerDmax, {0, 0, 0}, {kPeerL, kPeerL, 1.0}, kPeerGap,
                                           kPeerSeed, material(0));
  if (specs.size() != kPeerN) throw std::runtime_error("bench: peer lattice holds too few spheres");
  core::SimParams prm;
  prm.dt = kPeerDt;
  prm.skin = kSkin;
  prm.gravity = {0, 0, -kGravity};
  prm.local_damping = kSettleDamping;
  prm.check_timestep = false;  // verified in settle() with critical_timestep()
  core::Simulation sim(prm);
  sim.add_particles(specs);
  add_peer_walls(sim, 0);
  shake(sim.particles());
  Packing p = settle(sim, "peer");
  p.path = path;
  save_packing(path, key, p);
  cached = std::move(p);
  return *cached;
}

// --- mixed packing ------------------------------------------------------------------------------
std::vector<core::ParticleSpec> mixed_lattice() {
  const core::ParticleSpec mat = material(0);
  auto large = core::lattice_spheres_in_cylinder(kMixLarge, kMixDmin, kMixDmax, kMixR, 0, 1.0, kMixGap, kMixSeed, mat);
  if (large.size() != kMixLarge) throw std::runtime_error("bench: mixed lattice holds too few spheres");
  // Small spheres at the body centres of the simple cubic lattice of the large ones (distance
  // a sqrt(3)/2 = 3.6 mm to the corner sites, well clear of r_large + r_small = 2.7 mm): even sites
  // first, then odd ones, skipping centres too close to the cylinder.
  const Real a = kMixDmax * kMixGap, rs = 0.5 * kMixDsmall;
  std::vector<core::ParticleSpec> out = large;
  std::size_t n_small = 0;
  for (std::size_t pass = 0; pass < 2 && n_small < kMixSmall; ++pass)
    for (std::size_t k = pass; k < large.size() && n_small < kMixSmall; k += 2) {
      core::ParticleSpec s = large[k];
      s.x += 0.5 * a, s.y += 0.5 * a, s.z += 0.5 * a;
      if (std::hypot(s.x, s.y) > kMixR - rs - 0.05 * a) continue;
      s.radius = rs;
      s.material = 1;
      out.push_back(s);
      ++n_small;
    }
  if (n_small != kMixSmall) throw std::runtime_error("bench: could not place the small spheres");
  return out;
}

const Packing& mixed_packing() {
  static std::optional<Packing> cached;
  if (cached) return *cached;
  const std::uint64_t key =
      fnv1a(describe("mixed", kMixDt,
                     {static_cast<double>(kMixLarge), static_cast<double>(kMixSmall), kMixDmin, kMixDmax, kMixDsmall,
                      kMixR, kMixDt, kMixGap, static_cast<double>(kMixSeed)}));
  const std::string path = cache_path("mixed_packing.bin");
  if (auto p = load_packing(path, key)) {
    std::fprintf(stderr, "[bench] mixed packing loaded from %s (settled in %llu steps, %.1f s)\n", path.c_str(),
                 static_cast<unsigned long long>(p->settle_steps), p->settle_seconds);
    cached = std::move(p);
    return *cached;
  }
  const auto specs = mixed_lattice();
  core::SimParams prm;
  prm.dt = kMixDt;
  prm.skin = kSkin;
  prm.gravity = {0, 0, -kGravity};
  prm.local_damping = kSettleDamping;
  prm.check_timestep = false;  // verified in settle() with critical_timestep()
  core::Simulation sim(prm);
  sim.add_particles(specs);
  add_mixed_walls(sim, 0);
  shake(sim.particles());
  Packing p = settle(sim, "mixed");
  p.path = path;
  save_packing(path, key, p);
  cached = std::move(p);
  return *cached;
}

// --- timed scenes ---------------------------------------------------------------------------------
std::vector<core::ParticleSpec> specs_from(const Packing& pk, Real mu) {
  std::vector<core::ParticleSpec> specs(pk.size(), material(mu));
  for (std::size_t i = 0; i < pk.size(); ++i) {
    specs[i].x = pk.x[i], specs[i].y = pk.y[i], specs[i].z = pk.z[i];
    specs[i].radius = pk.r[i];
  }
  return specs;
}

void apply_damping(core::SimParams& p, Damping d) {
  p.has_viscous = d == Damping::viscous;
  p.beta_n = d == Damping::viscous ? kBetaN : 0;
  p.beta_s = 0;
  p.local_damping = d == Damping::viscous ? 0.0 : (d == Damping::local ? 0.2 : 0.7);
}

void warm_up(Scene& sc) {
  const auto t0 = Clock::now();
  sc.sim->run(kWarmupSteps);
  sc.warmup_steps = kWarmupSteps;
  sc.warmup_seconds = seconds_since(t0);
  const ContactCounts c = count_contacts(*sc.sim);
  const Real crit = sc.sim->critical_timestep();
  const Real n = static_cast<Real>(sc.sim->particles().size());
  std::fprintf(stderr,
               "[bench] scene %s ready: warm-up %llu steps in %.1f s; pairs=%zu (%.2f/particle), contacts "
               "ball-ball=%zu ball-wall=%zu (Z pp=%.3f, Z incl. walls=%.3f); KE=%.3e J; critical dt %.3g s "
               "(dt=%g s%s)\n",
               sc.name.c_str(), static_cast<unsigned long long>(sc.warmup_steps), sc.warmup_seconds, c.pairs,
               static_cast<Real>(c.pairs) / n, c.ball_ball, c.ball_wall, 2 * static_cast<Real>(c.ball_ball) / n,
               (2 * static_cast<Real>(c.ball_ball) + static_cast<Real>(c.ball_wall)) / n,
               kinetic_energy(sc.sim->particles()), crit, sc.sim->params().dt,
               sc.sim->params().dt < crit ? ", OK" : ", WARNING: dt above the estimate");
}

}  // namespace

std::unique_ptr<core::Simulation> make_peer_simulation(const Packing& pk, Damping d) {
  core::SimParams prm;
  prm.dt = kPeerDt;
  prm.skin = kSkin;
  prm.gravity = {0, 0, -kGravity};
  prm.check_timestep = false;  // checked once after the warm-up (warm_up prints the estimate)
  apply_damping(prm, d);
  auto sim = std::make_unique<core::Simulation>(prm);
  sim->add_particles(specs_from(pk, kMu));
  add_peer_walls(*sim, kMu);
  return sim;
}

PeerSceneFacts peer_scene_facts() noexcept {
  return PeerSceneFacts{kDensity, kBallK / 2, kMu,       kGravity,  kPeerDt,     kSkin,
                        kPeerL,   kBetaN,     kPeerDmin, kPeerDmax, kWarmupSteps};
}

Scene& peer_scene(Damping d) {
  static std::unique_ptr<Scene> scenes[3];
  auto& slot = scenes[static_cast<int>(d)];
  if (slot) return *slot;
  const Packing& pk = peer_packing();
  auto sc = std::make_unique<Scene>();
  sc->name = std::string("peer/") + to_string(d);
  sc->packing = pk;
  sc->sim = make_peer_simulation(pk, d);
  warm_up(*sc);
  slot = std::move(sc);
  return *slot;
}

Scene& mixed_scene() {
  static std::unique_ptr<Scene> scene;
  if (scene) return *scene;
  const Packing& pk = mixed_packing();
  auto sc = std::make_unique<Scene>();
  sc->name = "mixed/pfc";
  sc->packing = pk;
  core::SimParams prm;
  prm.dt = kMixDt;
  prm.skin = kSkin;
  prm.gravity = {0, 0, -kGravity};
  prm.check_timestep = false;
  apply_damping(prm, Damping::pfc);
  sc->sim = std::make_unique<core::Simulation>(prm);
  sc->sim->add_particles(specs_from(pk, kMu));
  add_mixed_walls(*sc->sim, kMu);
  warm_up(*sc);
  scene = std::move(sc);
  return *scene;
}

ContactCounts count_contacts(const core::Simulation& sim) {
  ContactCounts c;
  const core::PairList& pl = sim.pairs();
  const core::WallContactList& wl = sim.wall_contacts();
  c.pairs = pl.size();
  c.wall_entries = wl.size();
  for (Real u : pl.overlap) c.ball_ball += u > 0;
  for (Real u : wl.overlap) c.ball_wall += u > 0;
  return c;
}

Real kinetic_energy(const core::ParticleStore& ps) {
  Real ke = 0;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    const Real v2 = ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i] + ps.vz[i] * ps.vz[i];
    const Real w2 = ps.wx[i] * ps.wx[i] + ps.wy[i] * ps.wy[i] + ps.wz[i] * ps.wz[i];
    const Real inertia = ps.inv_inertia[i] > 0 ? 1 / ps.inv_inertia[i] : 0;
    ke += 0.5 * (ps.mass[i] * v2 + inertia * w2);
  }
  return ke;
}

}  // namespace dem::bench
