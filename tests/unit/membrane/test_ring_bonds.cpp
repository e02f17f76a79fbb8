// The membrane's ring-array contact-bond kernel (RingBonds) against the generic BondStore
// contact-bond path on a perturbed membrane (same physics: forces, moments, energy, timestep,
// breakage), bitwise thread invariance at 1, 2 and 4 threads, and the checkpoint state round trip.
#include <catch2/catch.hpp>
#include <tbb/global_control.h>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>
#include <vector>
#include "support/membrane_scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {

membrane::MembraneParams ring_params(Real strength, Real mu) {
  membrane::MembraneParams mp = membrane::legacy_defaults();  // the engine defaults these tests were written on
  mp.hoop_relief = false;
  mp.has_skirts = false;
  mp.bond_strength = strength;
  mp.friction = mu;
  mp.shear_rotation = membrane::RingBonds::ShearRotation::exact;  // BondStore's law (first_order: its own test)
  return mp;
}

/// The reference: the same balls, walls and parameters in a second simulation whose ring-array
/// neighbours are contact bonds of a BondStore (the path the membrane used before RingBonds), in
/// the membrane's old bond order (east, up_a, up_b per ball).
struct Reference {
  std::unique_ptr<Simulation> sim;
  std::unique_ptr<core::BondStore> bonds;
};
Reference make_reference(const MembraneScene& a, Real strength) {
  Reference r;
  r.sim = std::make_unique<Simulation>(a.sim->params());
  for (std::size_t w = 0; w < 2; ++w) {
    const auto& g = a.sim->wall(w);
    const auto& wp = a.sim->wall_props(w);
    r.sim->add_disc({g.px, g.py, g.pz}, {g.nx, g.ny, g.nz}, g.radius, wp.k_n, wp.k_s, wp.mu, wp.name);
  }
  const auto& ps = a.sim->particles();
  const auto& m = *a.mem;
  std::vector<core::ParticleSpec> specs;
  for (std::size_t i = m.begin(); i < m.begin() + m.n_balls(); ++i) {
    core::ParticleSpec s;
    s.x = ps.x[i], s.y = ps.y[i], s.z = ps.z[i], s.radius = ps.radius[i];
    s.density = m.params().density, s.k_n = ps.k_n[i], s.k_s = ps.k_s[i], s.mu = ps.mu[i];
    s.group = ps.group[i];
    s.flags = ps.free_t[i] > 0 ? 0 : core::kFixedTranslation | core::kFixedRotation;
    specs.push_back(s);
  }
  r.sim->add_particles(specs, false);
  r.sim->exclude_group_pair(1, 1);
  r.bonds = std::make_unique<core::BondStore>(*r.sim);
  const auto& rb = m.ring_bonds();
  const core::ContactBondStrength st{strength, strength};
  for (std::size_t b = 0; b < m.n_balls(); ++b)
    for (std::size_t s = 0; s < rb.kSlots; ++s)
      if (rb.has_slot(b, s)) r.bonds->add_contact_bond(static_cast<Index>(b), static_cast<Index>(rb.partner(b, s)), st);
  return r;
}

/// Same random perturbation of positions (all balls), velocities and spins (free balls only).
void perturb(Simulation& sim, std::size_t begin, std::size_t n, std::uint64_t seed, Real dx, Real v, Real w) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<Real> u(-1, 1);
  auto& ps = sim.particles();
  for (std::size_t i = begin; i < begin + n; ++i) {
    ps.x[i] += dx * u(rng), ps.y[i] += dx * u(rng), ps.z[i] += dx * u(rng);
    const Real vx = v * u(rng), vy = v * u(rng), vz = v * u(rng), wx = w * u(rng), wy = w * u(rng), wz = w * u(rng);
    if (ps.free_t[i] > 0) ps.vx[i] = vx, ps.vy[i] = vy, ps.vz[i] = vz;
    if (ps.free_r[i] > 0) ps.wx[i] = wx, ps.wy[i] = wy, ps.wz[i] = wz;
  }
}

/// max_i |a_i - b_i| / max_i |b_i| over the membrane balls (ball i of a at a0 + i, of b at i) for
/// the vectors (x, y, z)[i] of three applied arrays.
template <class V> Real rel_diff(const V& ax, const V& ay, const V& az, std::size_t a0, const V& bx, const V& by,
                                 const V& bz, std::size_t n) {
  Real d = 0, s = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const Real ex = ax[a0 + i] - bx[i], ey = ay[a0 + i] - by[i], ez = az[a0 + i] - bz[i];
    d = std::max(d, std::sqrt(ex * ex + ey * ey + ez * ez));
    s = std::max(s, std::sqrt(bx[i] * bx[i] + by[i] * by[i] + bz[i] * bz[i]));
  }
  return s > 0 ? d / s : d;
}

/// Steps both runs and compares the membrane balls' applied forces and moments after every step:
/// to 1e-12 over the first 10 steps, then to 1e-9. (The two kernels differ by round-off only, but
/// once positions differ by an ulp, U_n = R_A + R_B - d inherits it amplified by d / U_n ~ 1e2-1e3,
/// so differences of ~1e-13 then grow with the dynamics.)
void compare(const MembraneScene& a, const Reference& r, int steps) {
  const std::size_t m0 = a.mem->begin(), n = a.mem->n_balls();
  for (int k = 0; k < steps; ++k) {
    a.sim->step();
    r.sim->step();
    const auto& pa = a.sim->particles();
    const auto& pr = r.sim->particles();
    const Real df = rel_diff(pa.ax, pa.ay, pa.az, m0, pr.ax, pr.ay, pr.az, n);
    const Real dt = rel_diff(pa.atx, pa.aty, pa.atz, m0, pr.atx, pr.aty, pr.atz, n);
    INFO("step " << k << ": relative differences of the forces " << df << ", of the moments " << dt);
    const Real tol = k < 10 ? 1e-12 : 1e-9;
    CHECK(df < tol);
    CHECK(dt < tol);
  }
}

/// Index of the first difference (bitwise), or -1 if equal (and of equal size).
long first_difference(const std::vector<Real>& a, const std::vector<Real>& b) {
  if (a.size() != b.size()) return static_cast<long>(std::min(a.size(), b.size()));
  for (std::size_t q = 0; q < a.size(); ++q)
    if (!(a[q] == b[q]) && !(std::isnan(a[q]) && std::isnan(b[q]))) return static_cast<long>(q);
  return -1;
}

}  // namespace

TEST_CASE("ring bonds: same forces, moments, energy and timestep as the BondStore contact-bond path",
          "[unit][membrane][bonds]") {
  auto a = make_membrane_scene(ring_params(1e100, 0.3), false);
  SimParams p = a.sim->params();
  p.track_energy = true;
  p.local_damping = 0;  // its sign(v) switch would turn round-off into O(alpha F) differences
  a.sim->set_params(p);
  REQUIRE(a.bonds->size() == 0);
  a.mem->ring_bonds().keep_overlap = true;  // for the per-bond check at the end
  Reference r = make_reference(a, 1e100);
  REQUIRE(r.bonds->size() == a.mem->ring_bonds().size());
  const std::size_t m0 = a.mem->begin(), n = a.mem->n_balls();
  perturb(*a.sim, m0, n, 11, 2e-5, 0.05, 50.0);
  perturb(*r.sim, 0, n, 11, 2e-5, 0.05, 50.0);
  compare(a, r, 30);
  // The resultants are really non-trivial: normal forces of O(10 N), moments from the shear springs.
  const auto& pa = a.sim->particles();
  Real f_max = 0, t_max = 0;
  for (std::size_t i = m0; i < m0 + n; ++i)
    f_max = std::max(f_max, std::fabs(pa.ax[i])), t_max = std::max(t_max, std::fabs(pa.atz[i]));
  INFO("max |F_x| " << f_max << " N, max |T_z| " << t_max << " N m");
  CHECK(f_max > 1);
  CHECK(t_max > 1e-6);
  // Positions after the run, energy ledger terms, the timestep estimate (stiffness hook chain).
  const auto& pr = r.sim->particles();
  Real dx = 0;
  for (std::size_t b = 0; b < n; ++b) dx = std::max(dx, std::fabs(pa.x[m0 + b] - pr.x[b]));
  CHECK(dx < 1e-15);
  CHECK(a.sim->energy().elastic_bonds == Approx(r.sim->energy().elastic_bonds).epsilon(1e-12));
  CHECK(a.sim->energy().elastic_bonds > 0);
  CHECK(a.sim->energy().kinetic == Approx(r.sim->energy().kinetic).epsilon(1e-12));
  // No external work: every applied load is internal (bond) in both runs.
  CHECK(std::fabs(a.sim->energy().work_body) < 1e-12 * a.sim->energy().elastic_bonds);
  CHECK(std::fabs(r.sim->energy().work_body) < 1e-12 * r.sim->energy().elastic_bonds);
  CHECK(a.sim->critical_timestep() == Approx(r.sim->critical_timestep()).epsilon(1e-12));
  CHECK(std::isfinite(a.sim->critical_timestep()));
  // Per-bond forces and lever moments (RingBonds::force, lever_moment) against the bond list's.
  const auto& rb = a.mem->ring_bonds();
  Real df = 0, f_ref = 0, dm = 0, m_ref = 0;
  std::size_t c = 0;
  for (std::size_t b = 0; b < n; ++b)
    for (std::size_t s = 0; s < rb.kSlots; ++s) {
      if (!rb.has_slot(b, s)) continue;
      const auto f = rb.force(b, s);
      const auto m = rb.lever_moment(b, s);
      // The bond list stores the moment on B, -l_B (n x F_s).
      const Real l_b = pr.radius[r.bonds->j[c]] - 0.5 * r.bonds->overlap[c];
      df = std::max(
          {df, std::fabs(f.x - r.bonds->f_x[c]), std::fabs(f.y - r.bonds->f_y[c]), std::fabs(f.z - r.bonds->f_z[c])});
      f_ref = std::max({f_ref, std::fabs(r.bonds->f_x[c]), std::fabs(r.bonds->f_y[c]), std::fabs(r.bonds->f_z[c])});
      dm = std::max(dm, std::fabs(-l_b * m.z - r.bonds->tj_z[c]));
      m_ref = std::max(m_ref, std::fabs(r.bonds->tj_z[c]));
      ++c;
    }
  CHECK(df < 1e-9 * f_ref);
  CHECK(dm < 1e-9 * m_ref);
}

TEST_CASE("ring bonds: breakage (tension and shear), frictional contact after breakage, as the BondStore",
          "[unit][membrane][bonds]") {
  const Real strength = 12.0;  // [N]: a fraction of the bonds fails under the perturbation below
  auto a = make_membrane_scene(ring_params(strength, 0.3), false);
  SimParams p = a.sim->params();
  p.track_energy = true;
  p.local_damping = 0;  // its sign(v) switch would turn round-off into O(alpha F) differences
  a.sim->set_params(p);
  Reference r = make_reference(a, strength);
  const std::size_t m0 = a.mem->begin(), n = a.mem->n_balls();
  perturb(*a.sim, m0, n, 5, 2e-5, 0.2, 200.0);
  perturb(*r.sim, 0, n, 5, 2e-5, 0.2, 200.0);
  compare(a, r, 40);
  const auto& la = a.mem->ring_bonds().breakage_log();
  const auto& lr = r.bonds->breakage_log();
  INFO("broken " << la.size() << " of " << a.mem->ring_bonds().size() << ", first at step "
                 << (la.empty() ? 0 : la.front().step) << ", last at step " << (la.empty() ? 0 : la.back().step));
  REQUIRE(la.size() == lr.size());
  CHECK(la.size() > 100);
  CHECK(la.size() < a.mem->ring_bonds().size() / 2);
  std::size_t n_tension = 0, n_shear = 0, n_open = 0;
  for (std::size_t q = 0; q < la.size(); ++q) {
    CHECK(la[q].step == lr[q].step);
    CHECK(la[q].mode == lr[q].mode);
    CHECK(la[q].id_a - m0 == lr[q].id_a);  // the reference balls have ids 0..n-1
    CHECK(la[q].id_b - m0 == lr[q].id_b);
    CHECK(la[q].x == Approx(lr[q].x).epsilon(1e-12));
    CHECK(la[q].energy == Approx(lr[q].energy).epsilon(1e-9).margin(1e-18));
    n_tension += la[q].mode == core::BreakMode::tension;
    n_shear += la[q].mode == core::BreakMode::shear;
    n_open += la[q].energy > 0;
  }
  INFO("tension " << n_tension << ", shear " << n_shear << ", dropped open " << n_open);
  CHECK(n_tension > 0);
  CHECK(n_shear > 0);
  CHECK(a.mem->ring_bonds().n_broken() == r.bonds->n_broken());
  CHECK(a.sim->energy().released_bonds == Approx(r.sim->energy().released_bonds).epsilon(1e-10));
  CHECK(a.sim->energy().dissipated_friction == Approx(r.sim->energy().dissipated_friction).epsilon(1e-9));
  CHECK(a.sim->energy().elastic_bonds == Approx(r.sim->energy().elastic_bonds).epsilon(1e-10));
  CHECK(a.sim->critical_timestep() == Approx(r.sim->critical_timestep()).epsilon(1e-12));
}

TEST_CASE("ring bonds: bitwise identical at 1, 2 and 4 threads (with breakage)", "[regression][membrane][threads]") {
  using Rot = membrane::RingBonds::ShearRotation;
  const Rot rot = GENERATE(Rot::exact, Rot::first_order);
  INFO("shear rotation " << (rot == Rot::exact ? "exact" : "first_order"));
  auto run = [rot](std::size_t threads, bool energy, std::size_t grain_rows = 2) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    membrane::MembraneParams mp = ring_params(6.0, 0.3);
    mp.shear_rotation = rot;
    auto s = make_membrane_scene(mp, false);
    SimParams p = s.sim->params();
    p.track_energy = energy;
    p.grain_particles = 256;
    s.sim->set_params(p);
    s.mem->ring_bonds().grain_rows = grain_rows;  // 2: many blocks
    s.mem->ring_bonds().keep_overlap = true;      // the output normals n_x, n_z are compared too
    perturb(*s.sim, s.mem->begin(), s.mem->n_balls(), 5, 2e-5, 0.2, 200.0);
    s.sim->run(60);
    const auto& ps = s.sim->particles();
    const auto& rb = s.mem->ring_bonds();
    std::vector<Real> out;
    for (std::size_t i = 0; i < ps.size(); ++i)
      out.insert(out.end(), {ps.x[i], ps.y[i], ps.z[i], ps.vx[i], ps.wz[i], ps.ax[i], ps.aty[i]});
    for (const auto* v : {&rb.fs_x, &rb.fs_y, &rb.fs_z, &rb.n_x, &rb.n_z}) out.insert(out.end(), v->begin(), v->end());
    for (const auto& rec : rb.breakage_log())
      out.insert(out.end(), {static_cast<Real>(rec.step), static_cast<Real>(rec.bond), rec.x, rec.energy});
    out.push_back(s.sim->energy().total());
    out.push_back(s.sim->energy().elastic_bonds);
    return out;
  };
  for (bool energy : {false, true}) {
    INFO("track_energy " << energy);
    const auto a = run(1, energy);
    INFO("values compared " << a.size());
    CHECK(first_difference(a, run(2, energy)) == -1);
    CHECK(first_difference(a, run(4, energy)) == -1);
    // Every ball sums the same terms in the same order wherever the block edges fall.
    CHECK(first_difference(a, run(2, energy, 1)) == -1);
    CHECK(first_difference(a, run(2, energy, 7)) == -1);
    CHECK(first_difference(a, run(2, energy, 1000)) == -1);
  }
}

TEST_CASE("ring bonds: checkpoint state round trip", "[unit][membrane][bonds]") {
  auto s = make_membrane_scene(ring_params(6.0, 0.3), false);
  perturb(*s.sim, s.mem->begin(), s.mem->n_balls(), 5, 2e-5, 0.2, 200.0);
  s.sim->run(20);
  const auto& rb = s.mem->ring_bonds();
  REQUIRE(rb.n_broken() > 0);
  core::OutArchive out;
  rb.save_state(out);
  // Into a default-constructed object (restore path) and into an initialised one of the same shape.
  membrane::RingBonds fresh;
  {
    core::InArchive in(out.bytes());
    fresh.load_state(in);
    CHECK(in.at_end());
  }
  auto s2 = make_membrane_scene(ring_params(6.0, 0.3), false);
  {
    core::InArchive in(out.bytes());
    s2.mem->ring_bonds().load_state(in);
  }
  for (const membrane::RingBonds* q : {&fresh, &s2.mem->ring_bonds()}) {
    CHECK(q->fs_x == rb.fs_x);
    CHECK(q->fs_z == rb.fs_z);
    CHECK(q->fs_y == rb.fs_y);
    CHECK(q->is_intact == rb.is_intact);
    CHECK(q->n_intact() == rb.n_intact());
    CHECK(q->breakage_log().size() == rb.breakage_log().size());
    CHECK(q->k_n() == rb.k_n());
    CHECK(q->grid().rows == rb.grid().rows);
  }
  // A membrane of another shape refuses it.
  auto s3 = make_membrane_scene(ring_params(6.0, 0.3), false, 1e-7, 0.02);
  core::InArchive in(out.bytes());
  CHECK_THROWS_AS(s3.mem->ring_bonds().load_state(in), core::ArchiveError);
}

// The first-order shear rotation (RingBonds::ShearRotation::first_order) against its analytic error.
// A loaded membrane is turned rigidly by theta per step about an oblique axis u through its centre
// (positions set exactly, v = omega x r, w = omega, so the shear increment V_s dt is zero and only
// the rotation acts on F_s). For a slot whose normal makes the angle g with u, the normal turns by
// a = theta sin g per step and the twist is phi = theta cos g; the projection shrinks |F_s| by
// sqrt(1 - a^2 cos^2 b) and the first-order twist grows it by sqrt(1 + phi^2), where b is the angle
// of F_s to the normal's direction of motion (u x n), constant in the rotating frame. After N steps:
//   |F_s,N| / |F_s,0| - 1 = -N theta^2 (sin^2 g cos^2 b - cos^2 g) / 2 + O((N theta^2)^2, N theta^3).
// With theta = 1e-3 and N = 1000 (1 rad in all) the prediction is up to 5e-4 and the neglected
// terms ~1e-6: checked to 2 % of N theta^2 / 2 (1e-5). The exact rotation keeps |F_s| to round-off:
// its floor here is the shear increment's, K_s dt V_s with V_s = 0 computed from velocities of
// omega R ~ 300 m/s, i.e. N K_s dt eps omega R ~ 4e-12 N after 1000 steps (checked: 1e-10 N). Both follow the rigid
// rotation's direction to O(theta^2) per step (the exact one too: it splits the turn into n_old -> n and the twist),
// checked to N theta^2 = 1e-3 rad; a scheme without the twist would be off by N theta cos g ~ 1 rad.
TEST_CASE("ring bonds: first-order shear rotation, |F_s| under a rigid rotation as predicted; exact keeps it",
          "[unit][membrane][bonds]") {
  using Rot = membrane::RingBonds::ShearRotation;
  const Rot rot = GENERATE(Rot::exact, Rot::first_order);
  INFO("shear rotation " << (rot == Rot::exact ? "exact" : "first_order"));
  membrane::MembraneParams mp = ring_params(1e100, 0.0);
  mp.shear_rotation = rot;
  auto s = make_membrane_scene(mp, false);
  auto& rb = s.mem->ring_bonds();
  const std::size_t m0 = s.mem->begin(), n = s.mem->n_balls();
  perturb(*s.sim, m0, n, 7, 2e-5, 0.2, 200.0);
  s.sim->run(20);  // shear springs loaded
  auto& ps = s.sim->particles();
  const Real dt = s.sim->params().dt, theta = 1e-3;
  const int steps = 1000;
  const kernels::Vec3<Real> c{0, 0, 0.05};  // the membrane's centre (H = 0.1 m)
  const Real ul = std::sqrt(1.0 + 0.25 + 0.09);
  const kernels::Vec3<Real> u{1 / ul, 0.5 / ul, 0.3 / ul}, w{u.x * theta / dt, u.y * theta / dt, u.z * theta / dt};
  std::vector<kernels::Vec3<Real>> x0(n);
  for (std::size_t b = 0; b < n; ++b) x0[b] = {ps.x[m0 + b] - c.x, ps.y[m0 + b] - c.y, ps.z[m0 + b] - c.z};
  auto rotate = [&](const kernels::Vec3<Real>& v, Real ang) {  // Rodrigues about u
    const Real co = std::cos(ang), si = std::sin(ang), ud = kernels::dot(u, v);
    const auto uxv = kernels::cross(u, v);
    return kernels::Vec3<Real>{co * v.x + si * uxv.x + (1 - co) * ud * u.x, co * v.y + si * uxv.y + (1 - co) * ud * u.y,
                               co * v.z + si * uxv.z + (1 - co) * ud * u.z};
  };
  auto place = [&](Real ang, bool moving) {
    for (std::size_t b = 0; b < n; ++b) {
      const auto r = rotate(x0[b], ang);
      const std::size_t i = m0 + b;
      ps.x[i] = c.x + r.x, ps.y[i] = c.y + r.y, ps.z[i] = c.z + r.z;
      const auto v = kernels::cross(w, r);
      ps.vx[i] = moving ? v.x : 0, ps.vy[i] = moving ? v.y : 0, ps.vz[i] = moving ? v.z : 0;
      ps.wx[i] = moving ? w.x : 0, ps.wy[i] = moving ? w.y : 0, ps.wz[i] = moving ? w.z : 0;
    }
  };
  place(0, false);
  rb.compute(*s.sim);  // at rest: F_s carried into the planes of the starting normals
  const std::vector<Real> f0x = rb.fs_x, f0y = rb.fs_y, f0z = rb.fs_z;
  for (int k = 1; k <= steps; ++k) {
    place(k * theta, true);
    rb.compute(*s.sim);
  }
  Real worst_mag = 0, worst_abs = 0, worst_dir = 0, largest_pred = 0, largest_f = 0;
  std::size_t checked = 0;
  for (std::size_t b = 0; b < n; ++b)
    for (std::size_t sl = 0; sl < rb.kSlots; ++sl) {
      if (!rb.has_slot(b, sl)) continue;
      const std::size_t kk = rb.slot_index(b, sl), q = rb.partner(b, sl);
      const kernels::Vec3<Real> f0{f0x[kk], f0y[kk], f0z[kk]}, f1{rb.fs_x[kk], rb.fs_y[kk], rb.fs_z[kk]};
      const Real m = std::sqrt(kernels::dot(f0, f0));
      if (m < 1e-3) continue;  // nearly unloaded slots: the relative change is round-off
      auto nv = x0[q] - x0[b];
      const Real nl = std::sqrt(kernels::dot(nv, nv));
      nv = {nv.x / nl, nv.y / nl, nv.z / nl};
      const Real cg = kernels::dot(u, nv), sg2 = 1 - cg * cg;
      auto mv = kernels::cross(u, nv);
      const Real ml = std::sqrt(kernels::dot(mv, mv));
      const Real cb = ml > 0 ? kernels::dot(f0, mv) / (ml * m) : Real(0);
      const Real pred = rot == Rot::exact ? 0 : -steps * theta * theta * (sg2 * cb * cb - cg * cg) / 2;
      const Real m1 = std::sqrt(kernels::dot(f1, f1)), rel = m1 / m - 1;
      worst_mag = std::max(worst_mag, std::fabs(rel - pred));
      worst_abs = std::max(worst_abs, std::fabs(m1 - m));
      largest_f = std::max(largest_f, m);
      largest_pred = std::max(largest_pred, std::fabs(pred));
      const auto fr = rotate(f0, steps * theta);  // the rigid rotation's F_s
      const auto d = f1 - fr;
      worst_dir = std::max(worst_dir, std::sqrt(kernels::dot(d, d)) / m);
      ++checked;
    }
  INFO("slots checked " << checked << ", largest predicted change " << largest_pred << ", worst |change - predicted| "
                        << worst_mag << ", worst ||F_s,N| - |F_s,0|| " << worst_abs << " N (largest |F_s| " << largest_f
                        << " N), worst direction error " << worst_dir << " rad");
  REQUIRE(checked > 1000);
  if (rot == Rot::exact) {
    CHECK(worst_abs < 1e-10);
  } else {
    CHECK(largest_pred > 2e-4);  // the effect is really measured
    CHECK(worst_mag < 0.02 * steps * theta * theta / 2);
  }
  CHECK(worst_dir < steps * theta * theta);
}

TEST_CASE("ring bonds: a tension spring of its own (tension_ratio < 1, the paper's Fig. 4b model)",
          "[unit][membrane][bonds]") {
  // Two membranes in the same perturbed state, one with the linear bond and one with a tension spring
  // 0.25 K_n. After one force evaluation each ball's resultant differs by exactly the stretched slots'
  // (K_t - K_n) U_n n (+ on B, - on A; U_n < 0 stretched, n from A to B), computed here from the linear
  // run's own U_n and normals; compressed slots, shear forces and moments are the same. Tolerance:
  // 1e-12 of the largest resultant (the two runs sum the same terms in the same order; only the
  // stretched slots' K differs, so any difference beyond round-off is a wrong spring).
  membrane::MembraneParams lin = ring_params(1e100, 0.0), ten = lin;
  ten.tension_ratio = 0.25;
  auto a = make_membrane_scene(lin, false);
  auto b = make_membrane_scene(ten, false);
  a.mem->ring_bonds().keep_overlap = b.mem->ring_bonds().keep_overlap = true;
  CHECK(b.mem->ring_bonds().k_t() == 0.25 * b.mem->ring_bonds().k_n());
  CHECK(a.mem->ring_bonds().k_t() == a.mem->ring_bonds().k_n());
  for (auto* s : {&a, &b}) perturb(*s->sim, s->mem->begin(), s->mem->n_balls(), 11, 2e-5, 0.2, 200.0);
  // The stiffness for the timestep takes the stiffer (compressive) spring: the same for both.
  CHECK(a.sim->critical_timestep() == b.sim->critical_timestep());
  a.sim->step();
  b.sim->step();
  const auto& rb = a.mem->ring_bonds();
  const std::size_t m0 = a.mem->begin(), n = a.mem->n_balls();
  std::vector<Real> ex(n, 0), ey(n, 0), ez(n, 0);
  const Real dk = 0.25 * rb.k_n() - rb.k_n();
  std::size_t stretched = 0, compressed = 0;
  for (std::size_t ball = 0; ball < n; ++ball)
    for (std::size_t sl = 0; sl < rb.kSlots; ++sl) {
      if (!rb.has_slot(ball, sl)) continue;
      const std::size_t kk = rb.slot_index(ball, sl), q = rb.partner(ball, sl);
      const Real u = rb.overlap[kk];
      (u < 0 ? stretched : compressed)++;
      if (u >= 0) continue;
      const Real f = dk * u;
      ex[q] += f * rb.n_x[kk], ey[q] += f * rb.n_y[kk], ez[q] += f * rb.n_z[kk];
      ex[ball] -= f * rb.n_x[kk], ey[ball] -= f * rb.n_y[kk], ez[ball] -= f * rb.n_z[kk];
    }
  REQUIRE(stretched > 100);
  REQUIRE(compressed > 100);
  const auto& pa = a.sim->particles();
  const auto& pb = b.sim->particles();
  Real scale = 0, err = 0, err_t = 0;
  for (std::size_t i = 0; i < n; ++i) {
    scale = std::max(scale, std::hypot(pa.ax[m0 + i], pa.ay[m0 + i], pa.az[m0 + i]));
    err = std::max(err, std::hypot(pb.ax[m0 + i] - pa.ax[m0 + i] - ex[i], pb.ay[m0 + i] - pa.ay[m0 + i] - ey[i],
                                   pb.az[m0 + i] - pa.az[m0 + i] - ez[i]));
    err_t = std::max(err_t, std::hypot(pb.atx[m0 + i] - pa.atx[m0 + i], pb.aty[m0 + i] - pa.aty[m0 + i],
                                       pb.atz[m0 + i] - pa.atz[m0 + i]));
  }
  INFO("largest resultant " << scale << " N, force error " << err << " N, moment difference " << err_t);
  CHECK(err < 1e-12 * scale);
  CHECK(err_t == 0);
}

TEST_CASE(
    "ring bonds: compressed latex bonds between rows, shear scaled by the compression ratio or kept elastic (of its own stiffness)",
    "[unit][membrane][bonds]") {
  // Row R + 1 of the membrane moved down by 5 % of the row pitch (its latex bonds to row R are
  // compressed) and given a constant tangential velocity v; compute() n times without moving the balls.
  // Elastic shear (interrow_shear_elastic): the stored shear force grows by K_s v dt per call, so
  // |F_s| = n K_s v dt (the turn of the bond between calls is zero: n_old = n). Scaled (the default):
  // F_s <- c (F_s - K_s v dt) each call, a geometric series bounded by c / (1 - c) K_s v dt.
  // With elastic shear and interrow_shear_ratio s: n s K_s v dt.
  const int variant = GENERATE(0, 1, 2);
  const bool elastic = variant > 0;
  const Real ratio = variant == 2 ? 0.25 : 1.0;
  INFO("interrow_shear_elastic = " << elastic << ", interrow_shear_ratio = " << ratio);
  membrane::MembraneParams mp = ring_params(1e100, 0.0);
  mp.latex_interrow = true;
  mp.interrow_compression_ratio = 0.5;
  mp.interrow_shear_elastic = elastic;
  mp.interrow_shear_ratio = ratio;
  auto s = make_membrane_scene(mp, false);
  auto& rb = s.mem->ring_bonds();
  rb.keep_overlap = true;
  auto& ps = s.sim->particles();
  const std::size_t m0 = s.mem->begin(), cols = s.mem->grid().cols, R = s.mem->grid().rows / 2;
  const Real dz = rb.interrow_dz[R], v = 1e-3, dt = s.sim->params().dt;
  for (std::size_t c = 0; c < cols; ++c) {
    const std::size_t i = m0 + (R + 1) * cols + c;
    ps.z[i] -= 0.05 * dz;
    const Real r = std::sqrt(ps.x[i] * ps.x[i] + ps.y[i] * ps.y[i]);
    ps.vx[i] = -v * ps.y[i] / r, ps.vy[i] = v * ps.x[i] / r, ps.vz[i] = 0;  // tangential, along the ring
    ps.wx[i] = ps.wy[i] = ps.wz[i] = 0;
  }
  for (std::size_t c = 0; c < cols; ++c) {  // row R at rest
    const std::size_t i = m0 + R * cols + c;
    ps.vx[i] = ps.vy[i] = ps.vz[i] = ps.wx[i] = ps.wy[i] = ps.wz[i] = 0;
  }
  const int n = 200;
  for (int k = 0; k < n; ++k) rb.compute(*s.sim, membrane::RingBonds::Apply{false, false});
  const std::size_t ball = R * cols + cols / 3;
  const std::size_t a = m0 + ball, b = m0 + rb.partner(ball, membrane::RingBonds::up_a);
  const kernels::Vec3<Real> e{ps.x[b] - ps.x[a], ps.y[b] - ps.y[a], ps.z[b] - ps.z[a]};
  const Real d = std::sqrt(kernels::dot(e, e));
  const kernels::Vec3<Real> nn{e.x / d, e.y / d, e.z / d};
  const auto f = rb.force(ball, membrane::RingBonds::up_a);
  const Real fn = kernels::dot(f, nn);
  const kernels::Vec3<Real> fs{f.x - fn * nn.x, f.y - fn * nn.y, f.z - fn * nn.z};
  const Real fs_mag = std::sqrt(kernels::dot(fs, fs));
  const Real u_n = rb.overlap[rb.slot_index(ball, membrane::RingBonds::up_a)];
  REQUIRE(u_n > 0);                                                                   // compressed
  CHECK(fn == Approx(mp.interrow_compression_ratio * rb.k_n() * u_n).epsilon(1e-9));  // force(): c K_n U_n
  // the relative tangential velocity of the pair (B's ring velocity, without its normal part)
  const kernels::Vec3<Real> vb{ps.vx[b], ps.vy[b], ps.vz[b]};
  const Real vn = kernels::dot(vb, nn);
  const Real vt = std::sqrt(kernels::dot(vb, vb) - vn * vn);
  const Real unit = rb.k_s() * vt * dt;
  INFO("|F_s| = " << fs_mag << " N, K_s v_t dt = " << unit << " N");
  if (elastic) CHECK(fs_mag == Approx(n * ratio * unit).epsilon(1e-6));
  else CHECK(fs_mag == Approx(unit).epsilon(1e-6));  // c / (1 - c) = 1 at c = 0.5, converged after 200 calls
}

TEST_CASE("membrane: interrow_shear_hoop_relief takes each row gap's mean hoop tension off the inter-row shear springs",
          "[unit][membrane][bonds]") {
  // Stored shear forces of every inter-row bond set to a uniform hoop tension T (the pull on B towards
  // A along the hoop) plus a bond-by-bond part; one update(). With the relief: (1) each gap's mean hoop
  // tension is 0 (round-off of the sum, ~1e-12 T); (2) each change lies in the sheet, normal to the bond
  // (no component along the bond or the radius); (3) the bond-by-bond part stays: every bond of a gap
  // lost the same hoop tension. Without it: the stored forces are untouched, bit for bit.
  const bool relief = GENERATE(false, true);
  INFO("interrow_shear_hoop_relief = " << relief);
  membrane::MembraneParams mp = ring_params(1e100, 0.0);
  mp.latex_interrow = true;
  mp.interrow_shear_hoop_relief = relief;
  auto s = make_membrane_scene(mp, false);
  auto& rb = s.mem->ring_bonds();
  const auto& ps = s.sim->particles();
  const std::size_t m0 = s.mem->begin(), cols = s.mem->grid().cols, rows = s.mem->grid().rows;
  using V = kernels::Vec3<Real>;
  struct Frame {
    V n, u, e;  // bond direction, radial and hoop (A to B) at the midpoint
  };
  auto frame = [&](std::size_t ball, std::size_t slot) {
    const std::size_t a = m0 + ball, q = m0 + rb.partner(ball, slot);
    const V dx{ps.x[q] - ps.x[a], ps.y[q] - ps.y[a], ps.z[q] - ps.z[a]};
    const Real d = std::sqrt(kernels::dot(dx, dx));
    const Real mx = 0.5 * (ps.x[q] + ps.x[a]), my = 0.5 * (ps.y[q] + ps.y[a]), rm = std::hypot(mx, my);
    V e{-my / rm, mx / rm, 0};
    if (dx.x * e.x + dx.y * e.y < 0) e = V{-e.x, -e.y, 0};
    return Frame{V{dx.x / d, dx.y / d, dx.z / d}, V{mx / rm, my / rm, 0}, e};
  };
  const Real T = 0.7;  // [N]
  std::vector<V> before(rb.fs_x.size());
  for (std::size_t row = 0; row + 1 < rows; ++row)
    for (std::size_t c = 0; c < cols; ++c)
      for (std::size_t slot : {std::size_t(membrane::RingBonds::up_a), std::size_t(membrane::RingBonds::up_b)}) {
        const std::size_t ball = row * cols + c, kk = rb.slot_index(ball, slot);
        const Frame f = frame(ball, slot);
        // in the sheet, normal to the bond: t = n x u, scaled so that its hoop component pulls with T
        V t = kernels::cross(f.n, f.u);
        const Real h = kernels::dot(t, f.e);
        if (std::fabs(h) < 0.2) continue;
        const Real local = 0.1 * std::sin(0.37 * static_cast<Real>(ball) + static_cast<Real>(slot));
        const Real a = -(T + local) / h;  // -fs . e = T + local
        rb.fs_x[kk] = a * t.x, rb.fs_y[kk] = a * t.y, rb.fs_z[kk] = a * t.z;
        before[kk] = V{rb.fs_x[kk], rb.fs_y[kk], rb.fs_z[kk]};
      }
  s.mem->update(/*ball_forces=*/false);
  Real worst_mean = 0, worst_off_sheet = 0, worst_local = 0, changed = 0;
  for (std::size_t row = 0; row + 1 < rows; ++row) {
    Real sum = 0, lost0 = 0;
    std::size_t cnt = 0;
    for (std::size_t c = 0; c < cols; ++c)
      for (std::size_t slot : {std::size_t(membrane::RingBonds::up_a), std::size_t(membrane::RingBonds::up_b)}) {
        const std::size_t ball = row * cols + c, kk = rb.slot_index(ball, slot);
        const V now{rb.fs_x[kk], rb.fs_y[kk], rb.fs_z[kk]}, b = before[kk];
        const V df{now.x - b.x, now.y - b.y, now.z - b.z};
        changed = std::max(changed, std::sqrt(kernels::dot(df, df)));
        if (b.x == 0 && b.y == 0 && b.z == 0) continue;
        const Frame f = frame(ball, slot);
        worst_off_sheet =
            std::max({worst_off_sheet, std::fabs(kernels::dot(df, f.n)), std::fabs(kernels::dot(df, f.u))});
        const Real lost = kernels::dot(df, f.e);  // = the hoop tension it lost (-df . e lowered by it)
        if (cnt == 0) lost0 = lost;
        worst_local = std::max(worst_local, std::fabs(lost - lost0));
        sum += -kernels::dot(now, f.e);
        ++cnt;
      }
    if (cnt > 0) worst_mean = std::max(worst_mean, std::fabs(sum / static_cast<Real>(cnt)));
  }
  INFO("max |mean hoop tension| " << worst_mean << " N, off-sheet change " << worst_off_sheet
                                  << " N, spread of the hoop tension lost " << worst_local << " N, max change "
                                  << changed << " N");
  if (relief) {
    CHECK(worst_mean < 1e-12 * T);
    CHECK(worst_off_sheet < 1e-12 * T);
    CHECK(worst_local < 1e-12 * T);
    CHECK(changed > 0.5 * T);
  } else {
    CHECK(changed == 0);
  }
}

TEST_CASE("membrane: interrow_shear_hoop_relief gives the same bits on the SIMD and the scalar path",
          "[unit][membrane][bonds][determinism]") {
  // Two copies of one sleeve, wrinkled and bulged (so that bonds of every orientation, hoop flips and
  // near-axial bonds occur), with every third inter-row bond broken, stored shear forces of mixed
  // sign (some -0), relieved once on each path: the stored forces must agree bit for bit, and move.
  membrane::MembraneParams mp = ring_params(1e100, 0.0);
  mp.latex_interrow = true;
  mp.interrow_shear_hoop_relief = true;
  auto simd = make_membrane_scene(mp, false), scalar = make_membrane_scene(mp, false);
  const std::size_t m0 = simd.mem->begin(), cols = simd.mem->grid().cols, rows = simd.mem->grid().rows;
  for (auto* s : {&simd, &scalar}) {
    auto& ps = s->sim->particles();
    auto& rb = s->mem->ring_bonds();
    for (std::size_t b = 0; b < cols * rows; ++b) {
      const std::size_t i = m0 + b;
      const Real t = static_cast<Real>(b);
      const Real scale = 1 + 0.04 * std::sin(0.05 * t) + 0.01 * std::sin(1.3 * t);  // bulge + wrinkles
      ps.x[i] *= scale, ps.y[i] *= scale;
      ps.z[i] += 2e-4 * std::sin(0.9 * t);
    }
    for (std::size_t kk = 0; kk < rb.fs_x.size(); ++kk) {
      const Real t = static_cast<Real>(kk);
      rb.fs_x[kk] = kk % 11 == 0 ? -0.0 : 0.3 * std::sin(0.71 * t);
      rb.fs_y[kk] = 0.3 * std::cos(0.43 * t), rb.fs_z[kk] = 0.1 * std::sin(0.17 * t);
    }
    for (std::size_t row = 0; row + 1 < rows; ++row)
      for (std::size_t c = 0; c < cols; c += 3)
        rb.is_intact[rb.slot_index(row * cols + c, membrane::RingBonds::up_a)] = 0;
  }
  const auto before = simd.mem->ring_bonds().fs_x;
  simd.mem->relieve_interrow_shear_hoop<kernels::SimdTag>();
  scalar.mem->relieve_interrow_shear_hoop<kernels::ScalarTag>();
  const auto &a = simd.mem->ring_bonds(), &b = scalar.mem->ring_bonds();
  const std::size_t bytes = a.fs_x.size() * sizeof(Real);
  CHECK(std::memcmp(a.fs_x.data(), b.fs_x.data(), bytes) == 0);
  CHECK(std::memcmp(a.fs_y.data(), b.fs_y.data(), bytes) == 0);
  CHECK(std::memcmp(a.fs_z.data(), b.fs_z.data(), bytes) == 0);
  std::size_t moved = 0;
  for (std::size_t kk = 0; kk < before.size(); ++kk) moved += a.fs_x[kk] != before[kk];
  INFO("SIMD lanes " << kernels::kBatch << ", stored shear forces moved: " << moved << " of " << before.size());
  CHECK(moved > before.size() / 3);
}

TEST_CASE("membrane: self_contact lets a fold lie on itself; lattice neighbours stay the ring kernel's",
          "[unit][membrane][bonds]") {
  // Ball B, four rows above ball A, is moved to lie on A (radially outside it, overlapping by 10 % of
  // a ball diameter): a fold of the sleeve onto itself. With self_contact the pair (A, B) is in the
  // pair list with that overlap and a repulsive force K U (K: the two balls' springs in series, the
  // law's linear rule); without it there is no membrane-membrane pair at all. Either way no pair of
  // lattice neighbours is in the list (their bonds are the ring kernel's).
  const bool self = GENERATE(false, true);
  INFO("self_contact = " << self);
  membrane::MembraneParams mp = ring_params(1e100, 0.0);
  mp.self_contact = self;
  auto s = make_membrane_scene(mp, false);
  auto& ps = s.sim->particles();
  const auto& rb = s.mem->ring_bonds();
  const std::size_t m0 = s.mem->begin(), cols = s.mem->grid().cols, n = s.mem->n_balls();
  const std::size_t a = m0 + 40 * cols + 7, b = m0 + 44 * cols + 7;
  const Real d_m = ps.radius[a] + ps.radius[b];
  const Real ra = std::hypot(ps.x[a], ps.y[a]), ux = ps.x[a] / ra, uy = ps.y[a] / ra;
  ps.x[b] = ps.x[a] + 0.9 * d_m * ux, ps.y[b] = ps.y[a] + 0.9 * d_m * uy, ps.z[b] = ps.z[a];
  s.sim->request_rebuild();
  s.sim->step();
  const auto& pl = s.sim->pairs();
  std::size_t mem_pairs = 0, neighbour_pairs = 0, found = 0;
  for (std::size_t c = 0; c < pl.size(); ++c) {
    const std::size_t i = pl.i[c], j = pl.j[c];
    if (i < m0 || i >= m0 + n || j < m0 || j >= m0 + n) continue;
    ++mem_pairs;
    for (std::size_t slot = 0; slot < membrane::RingBonds::kSlots; ++slot)
      for (const auto& [p, q] : {std::pair{i, j}, std::pair{j, i}})
        if (rb.has_slot(p - m0, slot) && rb.partner(p - m0, slot) + m0 == q) ++neighbour_pairs;
    if ((i == a && j == b) || (i == b && j == a)) {
      ++found;
      const Real u = pl.overlap[c];
      const Real f_n = pl.f_x[c] * pl.n_x[c] + pl.f_y[c] * pl.n_y[c] + pl.f_z[c] * pl.n_z[c];  // on j, along i -> j
      const Real k = ps.k_n[a] * ps.k_n[b] / (ps.k_n[a] + ps.k_n[b]);
      INFO("overlap " << u << " m (expected ~" << 0.1 * d_m << "), normal force " << f_n << " N, K U = " << k * u);
      CHECK(u == Approx(0.1 * d_m).epsilon(0.05));  // one step of motion from the placed overlap
      CHECK(f_n == Approx(k * u).epsilon(1e-9));
    }
  }
  CHECK(neighbour_pairs == 0);
  if (self) {
    CHECK(found == 1);
  } else {
    CHECK(mem_pairs == 0);
  }
}
