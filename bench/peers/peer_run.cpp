// peer_run: TriaxDEM on the peers' benchmark packing, timed like LAMMPS's `run` (issue 18 item 1).
//
//   peer_run --data bench.data [--threads N] [--warmup 2000] [--steps 20000] [--positions FILE]
//   peer_run --version
//
// Reads a LAMMPS data file (atom_style sphere / granular: "id type diameter density x y z", ids 1..N,
// spheres at rest), builds the peer scene on it with the same builder as bm_step's peer scene
// (bench_scenes: kn = ks = 1e6 N/m per contact, mu = 0.5 on balls and walls, floor + 4 side planes
// of a 60 x 60 mm box, gravity 1000 m/s^2 down, dt = 1e-6 s, skin 0.3 mm, normal dashpots at 0.47 of
// critical and no local damping), then with `threads` TBB threads (tbb::global_control) runs an
// untimed warm-up and the timed steps. Prints one JSON line on stdout (progress on stderr):
// particle-steps/s = N * steps / timed wall seconds; the neighbour-list sizes; the coordination at the end (contacts
// with overlap > 0 at the last force evaluation: Z pp = 2 * ball-ball / N, Z incl. walls also counts ball-wall
// contacts); kinetic energy (translational and rotational, from the leap-frog mid-step velocities) after the warm-up
// and at the end; and, for the record, the LAMMPS-equivalent dashpot of the actual contacts (LAMMPS's gamma_n m_eff as
// a fraction of critical, which varies with m_eff, against TriaxDEM's single fraction). --positions writes the final "x
// y z r" per sphere in the data file's id order, for the one contact count that bench/peers/make_table.py applies to
// every code.
#include <tbb/global_control.h>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>
#include "bench_scenes.hpp"
#include "dem/config.hpp"

namespace {

namespace core = dem::core;
using dem::Real;

struct Options {
  std::string data, positions;
  int threads = 1;
  std::uint64_t warmup = 0, steps = 20000;
  bool warmup_set = false;
};

[[noreturn]] void fail(const std::string& msg, int code = 2) {
  std::fprintf(stderr, "peer_run: %s\n", msg.c_str());
  std::exit(code);
}

std::string version_line() {
  return std::string("peer_run ") + DEM_VERSION + " (git " + DEM_GIT_HASH + ", " + DEM_COMPILER + ", SIMD " +
         DEM_SIMD_CHOICE + ": " + dem::kernels::simd_arch_name() + " x" + std::to_string(dem::kernels::kBatch) + ", " +
         std::to_string(dem::kernels::kLanes) + " virtual lanes)";
}

std::uint64_t parse_count(const std::string& opt, const char* v) {
  char* end = nullptr;
  const unsigned long long n = std::strtoull(v, &end, 10);
  if (!*v || *end || v[0] == '-') fail(opt + " needs a non-negative integer, got '" + v + "'");
  return n;
}

Options parse(int argc, char** argv) {
  Options o;
  for (int a = 1; a < argc; ++a) {
    const std::string opt = argv[a];
    if (opt == "--version") {
      std::printf("%s\n", version_line().c_str());
      std::exit(0);
    }
    if (opt == "--help" || opt == "-h") {
      std::printf("usage: peer_run --data FILE [--threads N] [--warmup N] [--steps N] [--positions FILE]\n");
      std::exit(0);
    }
    if (a + 1 >= argc) fail("option " + opt + " needs a value (see --help)");
    const char* v = argv[++a];
    if (opt == "--data") o.data = v;
    else if (opt == "--positions") o.positions = v;
    else if (opt == "--threads") {
      const std::uint64_t t = parse_count(opt, v);
      if (t < 1 || t > 1024) fail("--threads must be in [1, 1024]");
      o.threads = static_cast<int>(t);
    } else if (opt == "--warmup") o.warmup = parse_count(opt, v), o.warmup_set = true;
    else if (opt == "--steps") {
      o.steps = parse_count(opt, v);
      if (o.steps == 0) fail("--steps must be at least 1");
    } else fail("unknown option " + opt + " (see --help)");
  }
  if (o.data.empty()) fail("--data FILE is required (see --help)");
  return o;
}

// --- the LAMMPS data file ---------------------------------------------------------------------------------
struct Sphere {
  Real d = 0, rho = 0, x = 0, y = 0, z = 0;
  bool seen = false;
};

std::vector<std::string> words(const std::string& line) {
  std::istringstream is(line.substr(0, line.find('#')));
  std::vector<std::string> w;
  for (std::string s; is >> s;) w.push_back(s);
  return w;
}

double to_real(const std::string& s, const std::string& where) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || *end || !std::isfinite(v)) fail(where + ": '" + s + "' is not a finite number");
  return v;
}

/// Reads "N atoms", the Atoms section (id type diameter density x y z [ix iy iz]) and, if present, a
/// Velocities section (which must be all zero: every code starts the benchmark from rest).
std::vector<Sphere> read_data(const std::string& path) {
  std::ifstream in(path);
  if (!in) fail("cannot open " + path);
  std::string line;
  std::size_t n = 0, lineno = 0;
  std::vector<Sphere> s;
  std::size_t n_atoms_read = 0;
  std::getline(in, line), ++lineno;  // the title line
  std::string section;
  while (std::getline(in, line)) {
    ++lineno;
    const auto w = words(line);
    const std::string where = path + ":" + std::to_string(lineno);
    if (w.empty()) continue;
    if (w.size() == 1 && std::isalpha(static_cast<unsigned char>(w[0][0]))) {
      section = w[0];
      if (section == "Atoms" || section == "Velocities") {
        if (n == 0) fail(where + ": section " + section + " before the 'N atoms' header line");
        s.resize(n);
      }
      continue;
    }
    if (section.empty()) {
      if (w.size() == 2 && w[1] == "atoms") n = static_cast<std::size_t>(to_real(w[0], where));
      continue;
    }
    if (section == "Atoms") {
      if (w.size() < 7) fail(where + ": an Atoms line needs 'id type diameter density x y z'");
      const double id = to_real(w[0], where);
      if (id < 1 || id > static_cast<double>(n) || id != std::floor(id))
        fail(where + ": atom id out of 1.." + std::to_string(n));
      Sphere& p = s[static_cast<std::size_t>(id) - 1];
      if (p.seen) fail(where + ": atom id " + w[0] + " given twice");
      p.seen = true;
      p.d = to_real(w[2], where), p.rho = to_real(w[3], where);
      p.x = to_real(w[4], where), p.y = to_real(w[5], where), p.z = to_real(w[6], where);
      ++n_atoms_read;
    } else if (section == "Velocities") {
      for (std::size_t k = 1; k < w.size(); ++k)
        if (to_real(w[k], where) != 0)
          fail(where +
               ": non-zero velocity; the benchmark starts every code from rest (write the packing "
               "with bench/peers/packing.py convert)");
    }
  }
  if (n == 0) fail(path + ": no 'N atoms' header line");
  if (n_atoms_read != n)
    fail(path + ": " + std::to_string(n_atoms_read) + " Atoms lines for " + std::to_string(n) + " atoms");
  return s;
}

/// Checks the file against the peer scene (the builder's materials and box) and returns the packing.
dem::bench::Packing to_packing(const std::vector<Sphere>& s, const std::string& path) {
  const auto f = dem::bench::peer_scene_facts();
  const Real tol = 1e-9;
  dem::bench::Packing pk;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const Sphere& p = s[i];
    const std::string who = path + ": atom " + std::to_string(i + 1);
    if (std::abs(p.rho - f.density) > tol * f.density)
      fail(who + ": density " + std::to_string(p.rho) + " is not the peer scene's " + std::to_string(f.density));
    if (p.d < f.d_min * (1 - tol) || p.d > f.d_max * (1 + tol))
      fail(who + ": diameter " + std::to_string(p.d) + " outside the peer scene's [2.5, 3.75] mm");
    if (p.x < 0 || p.x > f.box || p.y < 0 || p.y > f.box || p.z < 0)
      fail(who + ": centre outside the 60 x 60 mm box above the floor");
    pk.x.push_back(p.x), pk.y.push_back(p.y), pk.z.push_back(p.z), pk.r.push_back(0.5 * p.d);
  }
  pk.path = path;
  return pk;
}

// --- measurements -------------------------------------------------------------------------------------------
struct Kinetic {
  Real trans = 0, rot = 0;
};

Kinetic kinetic(const core::ParticleStore& ps) {
  Kinetic k;
  for (std::size_t i = 0; i < ps.size(); ++i) {
    k.trans += 0.5 * ps.mass[i] * (ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i] + ps.vz[i] * ps.vz[i]);
    const Real inertia = ps.inv_inertia[i] > 0 ? 1 / ps.inv_inertia[i] : 0;
    k.rot += 0.5 * inertia * (ps.wx[i] * ps.wx[i] + ps.wy[i] * ps.wy[i] + ps.wz[i] * ps.wz[i]);
  }
  return k;
}

/// LAMMPS's normal dashpot gamma_n m_eff (gamma_n = 2e5 1/s) as a fraction of the critical 2 sqrt(m_eff k)
/// over the touching contacts: mean, min, max, for ball-ball and ball-wall contacts separately.
struct BetaStats {
  Real mean = 0, min = std::numeric_limits<Real>::infinity(), max = 0;
  std::size_t n = 0;
  void add(Real b) { mean += b, min = std::min(min, b), max = std::max(max, b), ++n; }
  void finish() { mean = n ? mean / static_cast<Real>(n) : 0; }
  std::string json(Real v) const;  // null without contacts
};

void lammps_beta(const core::Simulation& sim, BetaStats& pp, BetaStats& pw) {
  constexpr Real kGammaN = 2e5;
  const Real k = dem::bench::peer_scene_facts().k_contact;
  const auto beta = [&](Real m_eff) { return kGammaN * m_eff / (2 * std::sqrt(m_eff * k)); };
  const core::ParticleStore& ps = sim.particles();
  const core::PairList& pl = sim.pairs();
  for (std::size_t c = 0; c < pl.size(); ++c)
    if (pl.overlap[c] > 0) {
      const Real ma = ps.mass[pl.i[c]], mb = ps.mass[pl.j[c]];
      pp.add(beta(ma * mb / (ma + mb)));
    }
  const core::WallContactList& wl = sim.wall_contacts();
  for (std::size_t c = 0; c < wl.size(); ++c)
    if (wl.overlap[c] > 0) pw.add(beta(ps.mass[wl.p[c]]));
  pp.finish(), pw.finish();
}

void write_positions(const core::ParticleStore& ps, const std::string& path) {
  const std::string tmp = path + ".tmp";
  FILE* f = std::fopen(tmp.c_str(), "w");
  if (!f) fail("cannot write " + tmp);
  std::fprintf(f, "# TriaxDEM peer_run final positions: x y z r [m], one sphere a line, in the data file's id order\n");
  for (std::size_t id = 0; id < ps.size(); ++id) {
    const std::size_t i = ps.index_of(static_cast<dem::Index>(id));
    std::fprintf(f, "%.12e %.12e %.12e %.12e\n", ps.x[i], ps.y[i], ps.z[i], ps.radius[i]);
  }
  if (std::fclose(f) != 0 || std::rename(tmp.c_str(), path.c_str()) != 0) fail("cannot write " + path);
}

std::string json_escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '"' || c == '\\') o += '\\';
    if (static_cast<unsigned char>(c) >= 0x20) o += c;
  }
  return o;
}

/// A JSON number, or null when not finite (the critical timestep of a scene without contacts is +inf).
std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4e", v);
  return buf;
}

std::string BetaStats::json(Real v) const { return n ? json_number(v) : "null"; }

double seconds(std::chrono::steady_clock::duration d) { return std::chrono::duration<double>(d).count(); }

}  // namespace

int main(int argc, char** argv) {
  Options o = parse(argc, argv);
  const auto facts = dem::bench::peer_scene_facts();
  if (!o.warmup_set) o.warmup = facts.warmup_steps;
  using Clock = std::chrono::steady_clock;
  try {
    const auto t_setup = Clock::now();
    const dem::bench::Packing pk = to_packing(read_data(o.data), o.data);
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, static_cast<std::size_t>(o.threads));
    auto sim = dem::bench::make_peer_simulation(pk, dem::bench::Damping::viscous);
    const core::ParticleStore& ps = sim->particles();
    const auto n = static_cast<double>(ps.size());
    std::fprintf(stderr, "peer_run: %zu spheres from %s, %d thread(s), warm-up %llu + timed %llu steps\n", ps.size(),
                 o.data.c_str(), o.threads, static_cast<unsigned long long>(o.warmup),
                 static_cast<unsigned long long>(o.steps));

    const auto t_warm = Clock::now();
    sim->run(o.warmup);
    const double warm_s = seconds(Clock::now() - t_warm);
    const Kinetic ke_warm = kinetic(ps);
    const Real crit = sim->critical_timestep();
    BetaStats beta_pp, beta_pw;
    lammps_beta(*sim, beta_pp, beta_pw);
    std::fprintf(stderr, "peer_run: warm-up %.1f s; KE %.4e J (+ rot %.4e J); critical dt %.3g s (dt %g s)\n", warm_s,
                 ke_warm.trans, ke_warm.rot, crit, sim->params().dt);

    const std::uint64_t rebuilds0 = sim->n_rebuilds();
    const auto t0 = Clock::now();
    sim->run(o.steps);
    const double timed_s = seconds(Clock::now() - t0);
    const std::uint64_t rebuilds = sim->n_rebuilds() - rebuilds0;

    const dem::bench::ContactCounts c = dem::bench::count_contacts(*sim);
    const Kinetic ke = kinetic(ps);
    if (!o.positions.empty()) write_positions(ps, o.positions);
    const double total_s = seconds(Clock::now() - t_setup);
    const double psps = n * static_cast<double>(o.steps) / timed_s;
    std::fprintf(stderr, "peer_run: timed %llu steps in %.2f s: %.4g particle-steps/s, %llu rebuilds\n",
                 static_cast<unsigned long long>(o.steps), timed_s, psps, static_cast<unsigned long long>(rebuilds));

    std::printf(
        "{\"code\": \"TriaxDEM\", \"version\": \"%s\", \"threads\": %d, \"n\": %zu, \"warmup_steps\": %llu, "
        "\"steps\": %llu, \"warmup_seconds\": %.4f, \"timed_seconds\": %.4f, \"process_seconds\": %.4f, "
        "\"particle_steps_per_second\": %.6e, \"steps_per_second\": %.4f, \"rebuilds_timed\": %llu, "
        "\"pair_list_entries\": %zu, \"wall_list_entries\": %zu, "
        "\"contacts_ball_ball\": %zu, \"contacts_ball_wall\": %zu, \"z_pp\": %.6f, \"z_incl_walls\": %.6f, "
        "\"ke_trans_after_warmup\": %.6e, \"ke_rot_after_warmup\": %.6e, \"ke_trans\": %.6e, \"ke_rot\": %.6e, "
        "\"critical_dt_after_warmup\": %s, \"dt\": %.3e, \"beta_n\": %.3f, "
        "\"lammps_beta_pp_mean\": %s, \"lammps_beta_pp_min\": %s, \"lammps_beta_pp_max\": %s, "
        "\"lammps_beta_wall_mean\": %s, \"lammps_beta_wall_min\": %s, \"lammps_beta_wall_max\": %s, "
        "\"positions\": \"%s\"}\n",
        json_escape(version_line()).c_str(), o.threads, ps.size(), static_cast<unsigned long long>(o.warmup),
        static_cast<unsigned long long>(o.steps), warm_s, timed_s, total_s, psps,
        static_cast<double>(o.steps) / timed_s, static_cast<unsigned long long>(rebuilds), c.pairs, c.wall_entries,
        c.ball_ball, c.ball_wall, 2 * static_cast<double>(c.ball_ball) / n,
        (2 * static_cast<double>(c.ball_ball) + static_cast<double>(c.ball_wall)) / n, ke_warm.trans, ke_warm.rot,
        ke.trans, ke.rot, json_number(crit).c_str(), sim->params().dt, sim->params().beta_n,
        beta_pp.json(beta_pp.mean).c_str(), beta_pp.json(beta_pp.min).c_str(), beta_pp.json(beta_pp.max).c_str(),
        beta_pw.json(beta_pw.mean).c_str(), beta_pw.json(beta_pw.min).c_str(), beta_pw.json(beta_pw.max).c_str(),
        json_escape(o.positions).c_str());
    return 0;
  } catch (const core::NumericalError& e) {
    fail(std::string("numerical failure: ") + e.what(), 3);
  } catch (const std::exception& e) {
    fail(e.what());
  }
}
