// Bonds against theory (docs/model.md §6 cases 7, 8, 9; §7.4): objectivity of bonded pairs, contact-bond
// strength/slip/zero bending, parallel-bond beam checks and a cantilever, and the energy ledger across
// a breakage cascade.
#include <catch2/catch.hpp>
#include <cmath>
#include <numbers>
#include "dem/core/bond_store.hpp"
#include "support/bond_scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {
constexpr Real kPi = std::numbers::pi;
const Real kA = kPi * 1e-6, kI = kPi * 1e-12 / 4, kJ = kPi * 1e-12 / 2;

Real norm3(Real x, Real y, Real z) { return std::sqrt(x * x + y * y + z * z); }

// Two kinematically driven balls of radius r touching at the origin (centres on the x axis).
struct Pair {
  Simulation sim;
  BondStore bonds;
  Pair(Real dt, Real r, Real gap, Real kn_ball = 1e7, Real mu = 0.5) : sim(exact_params(dt)), bonds(sim) {
    std::vector<ParticleSpec> v{sphere(-r - 0.5 * gap, 0, 0, r, kn_ball, kn_ball, mu),
                                sphere(r + 0.5 * gap, 0, 0, r, kn_ball, kn_ball, mu)};
    v[0].flags = v[1].flags = kFixedTranslation | kFixedRotation;
    sim.add_particles(v);
  }
  std::size_t I(Index id) { return sim.particles().index_of(id); }
};
}  // namespace

// ---------------------------------------------------------------------------------------------------
// Case 7 with bonds: rigid rotation, 90 deg in 1000 steps (driven as in test_contact_validation.cpp).
namespace {
struct Objectivity {
  Real d_force = 0, d_moment = 0, f0 = 0, m0 = 0;
};
Objectivity rotate_bonded_pair(BondKind kind, int axis) {
  const Real r = 1.5e-3, dt = 1e-6;
  // Contact bond: a small gap, so the bond carries tension. Parallel bond: overlapping, so the linear
  // contact (still in the pair list) acts underneath it.
  Pair p(dt, r, kind == BondKind::contact ? 2e-7 : -1e-6);
  if (kind == BondKind::contact) p.bonds.add_contact_bond(0, 1);
  else p.bonds.add_parallel_bond(0, 1, case9_bond());
  auto& ps = p.sim.particles();
  // Build a general state: slide 1 along y and z, pull it apart, spin it about y and x (twist).
  ps.vy[p.I(1)] = 0.01, ps.vz[p.I(1)] = 0.004, ps.vx[p.I(1)] = 0.002;
  ps.wy[p.I(1)] = 0.3, ps.wx[p.I(1)] = 0.2, ps.wz[p.I(1)] = -0.1;
  p.sim.run(5);
  ps.vx[p.I(1)] = ps.vy[p.I(1)] = ps.vz[p.I(1)] = 0;
  ps.wx[p.I(1)] = ps.wy[p.I(1)] = ps.wz[p.I(1)] = 0;
  ps.y[p.I(1)] = ps.z[p.I(1)] = 0;  // back onto the x axis (history is incremental: not moved)
  p.sim.run(2);
  Objectivity out;
  const std::size_t j0 = p.I(1);
  out.f0 = norm3(ps.fx[j0], ps.fy[j0], ps.fz[j0]);
  out.m0 = norm3(ps.tx[j0], ps.ty[j0], ps.tz[j0]);
  const int n = 1000;
  const Real theta = 0.5 * kPi / n;
  const Real x_start[2][3] = {{ps.x[p.I(0)], ps.y[p.I(0)], ps.z[p.I(0)]}, {ps.x[p.I(1)], ps.y[p.I(1)], ps.z[p.I(1)]}};
  auto rotated = [&](const Real* q, Real ang, Real* o) {
    const Real c = std::cos(ang), s = std::sin(ang);
    if (axis == 2) o[0] = c * q[0] - s * q[1], o[1] = s * q[0] + c * q[1], o[2] = q[2];
    else o[0] = q[0], o[1] = c * q[1] - s * q[2], o[2] = s * q[1] + c * q[2];
  };
  for (int k = 1; k <= n; ++k) {
    for (Index b = 0; b < 2; ++b) {
      Real now[3], before[3];
      rotated(x_start[b], k * theta, now);
      rotated(x_start[b], (k - 1) * theta, before);
      const std::size_t i = p.I(b);
      ps.x[i] = now[0], ps.y[i] = now[1], ps.z[i] = now[2];
      ps.vx[i] = (now[0] - before[0]) / dt, ps.vy[i] = (now[1] - before[1]) / dt, ps.vz[i] = (now[2] - before[2]) / dt;
      const Real w = std::sin(theta) / dt;
      ps.wx[i] = axis == 0 ? w : 0, ps.wy[i] = 0, ps.wz[i] = axis == 2 ? w : 0;
    }
    p.sim.step();
    const std::size_t j = p.I(1);
    out.d_force = std::max(out.d_force, std::fabs(norm3(ps.fx[j], ps.fy[j], ps.fz[j]) - out.f0) / out.f0);
    out.d_moment = std::max(out.d_moment, std::fabs(norm3(ps.tx[j], ps.ty[j], ps.tz[j]) - out.m0) / out.m0);
  }
  REQUIRE(p.bonds.n_intact() == 1);
  return out;
}
}  // namespace

TEST_CASE("bonds case 7: rigid rotation of a bonded pair keeps |F| and |M| (1e-6)", "[validation][bonds]") {
  for (BondKind kind : {BondKind::contact, BondKind::parallel}) {
    for (int axis : {2, 0}) {
      const auto o = rotate_bonded_pair(kind, axis);
      INFO((kind == BondKind::contact ? "contact" : "parallel")
           << " bond, axis " << axis << ": |F0| " << o.f0 << " |M0| " << o.m0 << " dF " << o.d_force << " dM "
           << o.d_moment);
      REQUIRE(o.f0 > 0);
      REQUIRE(o.m0 > 0);
      // 1e-6 relative (docs/model.md §6 case 7): rotate_shear is exact up to round-off and the kinematics
      // make the discrete relative slip and relative rotation of a rigid motion zero.
      CHECK(o.d_force < 1e-6);
      CHECK(o.d_moment < 1e-6);
    }
  }
}

// ---------------------------------------------------------------------------------------------------
// Case 8: contact bond.
TEST_CASE("bonds case 8: contact bond in tension: F = K_n gap up to F_n^c, then 0", "[validation][bonds]") {
  const Real r = 1.5e-3, dt = 1e-6, v = 0.01;
  Pair p(dt, r, 0.0);
  const Real K_n = 5e6;  // series rule of 1e7 and 1e7
  const Real Fc = 10.0;
  p.bonds.add_contact_bond(0, 1, ContactBondStrength{Fc, 1e100});
  auto& ps = p.sim.particles();
  ps.vx[p.I(1)] = v;
  Real max_err = 0, last_intact = 0;
  std::uint64_t broke_at = 0;
  (void)broke_at;
  for (int s = 0; s < 1000; ++s) {
    p.sim.step();
    const std::size_t j = p.I(1), i = p.I(0);
    const Real gap = (ps.x[j] - ps.x[i]) - 2 * r;  // positions after the step: the force used gap before
    const Real gap_used = gap - v * dt;
    if (p.bonds.n_intact() == 1) {
      max_err = std::max(max_err, std::fabs(ps.fx[j] - (-K_n * gap_used)));
      last_intact = -ps.fx[j];
    } else {
      if (!broke_at) broke_at = p.sim.step_count();
      CHECK(ps.fx[j] == 0.0);  // force drops to exactly zero once broken and open
      CHECK(ps.fy[j] == 0.0);
    }
  }
  REQUIRE(p.bonds.n_broken() == 1);
  REQUIRE(p.bonds.breakage_log().size() == 1);
  const auto& rec = p.bonds.breakage_log()[0];
  CHECK(rec.mode == BreakMode::tension);
  INFO("max |F - K_n gap| " << max_err << " N, last intact tension " << last_intact << " N");
  // Absolute (total) normal force, exact up to the round-off of the positions (~1e-15 m after 1000
  // leap-frog updates, times K_n = 5e6 N/m): 1e-8 N, i.e. 1e-9 of the strength.
  CHECK(max_err < 1e-8);
  CHECK(last_intact < Fc);                                         // held below the strength ...
  CHECK(last_intact > Fc - K_n * v * dt * 1.0001);                 // ... and broke within one step's increment (0.05 N)
  CHECK(std::fabs(rec.x) < 1e-5);                                  // contact point near the origin (mid-gap)
  CHECK(rec.energy == Approx(0.5 * Fc * Fc / K_n).epsilon(0.02));  // released spring energy
}

TEST_CASE("bonds case 8: contact bond in shear: F_s = K_s u up to F_s^c, then mu F_n slip", "[validation][bonds]") {
  const Real r = 1.5e-3, dt = 1e-6, v = 0.01, mu = 0.3;
  Pair p(dt, r, -1e-6, 1e7, mu);  // overlap 1 um: F_n = 5 N compression
  const Real K = 5e6, Fsc = 3.0;
  p.bonds.add_contact_bond(0, 1, ContactBondStrength{1e100, Fsc});
  auto& ps = p.sim.particles();
  ps.vy[p.I(1)] = v;
  Real max_err = 0, max_slip_err = 0, last_fs = 0;
  int n_slip_checked = 0;
  bool exceeded_coulomb = false;
  std::uint64_t broke = 0;
  for (int s = 0; s < 2000; ++s) {
    p.sim.step();
    const std::size_t j = p.I(1);
    const Real fs = std::hypot(p.bonds.fs_x[0], p.bonds.fs_y[0], p.bonds.fs_z[0]);
    const Real fn = K * p.bonds.overlap[0];
    if (p.bonds.n_intact() == 1) {
      // The shear spring has seen s + 1 increments of v dt (the first step already uses v).
      const Real u = (s + 1) * v * dt;
      max_err = std::max(max_err, std::fabs(fs - K * u) / (K * u));
      last_fs = fs;
      exceeded_coulomb |= fs > 1.01 * mu * fn;  // no Coulomb limit while intact (it would cap at 1.5 N)
    } else {
      if (!broke) broke = p.sim.step_count();
      if (p.sim.step_count() > broke + 1) {  // slip-limited from the update after the break
        max_slip_err = std::max(max_slip_err, std::fabs(fs - mu * fn) / (mu * fn));
        ++n_slip_checked;
      }
      (void)j;
    }
  }
  REQUIRE(p.bonds.breakage_log().size() == 1);
  CHECK(p.bonds.breakage_log()[0].mode == BreakMode::shear);
  CHECK(exceeded_coulomb);
  INFO("shear stiffness error " << max_err << ", slip plateau error " << max_slip_err << ", last intact " << last_fs);
  // 1e-4: the normal tilts by u/(2r) < 4e-4 rad while sliding, which changes the in-plane increment by
  // O((u/2r)^2); the series stiffness is exact.
  CHECK(max_err < 1e-4);
  CHECK(last_fs < Fsc);
  CHECK(last_fs > Fsc - K * v * dt * 1.0001);
  REQUIRE(n_slip_checked > 100);
  CHECK(max_slip_err < 1e-12);  // the slip plateau is exactly mu F_n
}

TEST_CASE("bonds case 8: a contact-bonded 3-ball chain bends with zero resistance", "[validation][bonds]") {
  // Chain 0-1-2 along x, touching; 0 and 1 fixed; 2 rolls (without slip) around 1, bending the chain
  // by alpha = 0.2 rad. Contact bonds transmit no moment: forces and moments stay at round-off. The
  // same kinematics with parallel bonds give the bending moment k̄_n I x (relative rotation).
  for (BondKind kind : {BondKind::contact, BondKind::parallel}) {
    const Real r = 1.5e-3, dt = 1e-6;
    Simulation sim(exact_params(dt));
    BondStore bonds(sim);
    std::vector<ParticleSpec> v{sphere(0, 0, 0, r), sphere(2 * r, 0, 0, r), sphere(4 * r, 0, 0, r)};
    for (auto& s : v) s.flags = kFixedTranslation | kFixedRotation;
    sim.add_particles(v);
    for (Index a : {0u, 1u}) {
      if (kind == BondKind::contact) bonds.add_contact_bond(a, a + 1);
      else {
        ParallelBondParams bp = case9_bond();
        bp.sigma_c = bp.tau_c = 1e100;  // elastic only here (1 N m would break a 0.0125 N m bond)
        bonds.add_parallel_bond(a, a + 1, bp);
      }
    }
    auto& ps = sim.particles();
    const int n = 2000;
    const Real d_alpha = 0.2 / n;
    Real max_f = 0, max_m = 0, rel_rot = 0;
    for (int k = 1; k <= n; ++k) {
      const std::size_t c = ps.index_of(2), b = ps.index_of(1);
      const Real a_now = k * d_alpha, a_before = (k - 1) * d_alpha;
      ps.x[c] = ps.x[b] + 2 * r * std::cos(a_now), ps.y[c] = ps.y[b] + 2 * r * std::sin(a_now);
      ps.vx[c] = 2 * r * (std::cos(a_now) - std::cos(a_before)) / dt;
      ps.vy[c] = 2 * r * (std::sin(a_now) - std::sin(a_before)) / dt;
      ps.wz[c] = 2 * std::sin(d_alpha) / dt;  // rolling: zero discrete slip at the contact point
      rel_rot += ps.wz[c] * dt;
      sim.step();
      const std::size_t q = ps.index_of(2);
      max_f = std::max(max_f, norm3(ps.fx[q], ps.fy[q], ps.fz[q]));
      max_m = std::max(max_m, norm3(ps.tx[q], ps.ty[q], ps.tz[q]));
    }
    const std::size_t q = ps.index_of(2);
    INFO("max |F| " << max_f << " N, max |M| " << max_m << " N m, final |M| " << norm3(ps.tx[q], ps.ty[q], ps.tz[q]));
    if (kind == BondKind::contact) {
      // Round-off only (chord velocities carry ~1e-13 m/s of rounding, K_s dt = 5 N s/m, 2000 steps):
      // the parallel bond under the same kinematics carries 2.5 N m/rad * 0.4 rad = 1 N m.
      CHECK(max_f < 1e-7);
      CHECK(max_m < 1e-9);
    } else {
      // Parallel bond: M̄_s = k̄_n I * relative rotation (0.4 rad here; 1e-9: exact, n fixed per step).
      CHECK(std::fabs(bonds.ms_z[1]) == Approx(3.183e12 * kI * rel_rot).epsilon(1e-6));
    }
  }
}

// ---------------------------------------------------------------------------------------------------
// Case 9: parallel bond beam-theory checks.
TEST_CASE("bonds case 9: parallel bond axial stiffness 1e7 N/m and tensile break at 50 N", "[validation][bonds]") {
  const Real r = 1.5e-3, dt = 1e-6, v = 1e-3;
  const Real kA_n = 3.183e12 * kA;
  CHECK(kA_n == Approx(1e7).epsilon(1e-4));  // k̄ A = 1e7 (3.183 vs 1/pi = 3.1831)
  SECTION("tension: F = k̄_n A delta, break at sigma_c A") {
    Pair p(dt, r, 0.0);
    p.bonds.add_parallel_bond(0, 1, case9_bond());
    auto& ps = p.sim.particles();
    ps.vx[p.I(1)] = v;
    Real max_err = 0, last = 0;
    for (int s = 0; s < 7000 && p.bonds.n_intact() == 1; ++s) {
      p.sim.step();
      if (p.bonds.n_intact() == 0) break;
      const Real delta = (s + 1) * v * dt;  // increments seen so far
      max_err = std::max(max_err, std::fabs(-ps.fx[p.I(1)] - kA_n * delta) / (kA_n * delta));
      last = -ps.fx[p.I(1)];
    }
    REQUIRE(p.bonds.breakage_log().size() == 1);
    CHECK(p.bonds.breakage_log()[0].mode == BreakMode::tension);
    INFO("axial stiffness error " << max_err << ", last intact " << last << " N");
    CHECK(max_err < 1e-9);  // incremental sum of equal increments: round-off only
    const Real F_c = 15.915e6 * kA;
    CHECK(F_c == Approx(50.0).epsilon(1e-4));
    CHECK(last < F_c);
    CHECK(last > F_c - kA_n * v * dt * 1.0001);
    p.sim.step();
    CHECK(ps.fx[p.I(1)] == 0.0);  // removed instantly; the gap is open so no linear contact either
  }
  SECTION("compression: bond plus linear contact, F = (k̄_n A + K_n) delta") {
    Pair p(dt, r, 0.0);
    p.bonds.add_parallel_bond(0, 1, case9_bond());
    auto& ps = p.sim.particles();
    ps.vx[p.I(1)] = -v;
    p.sim.run(200);
    // Linear contact: absolute K_n U_n with U_n = 200 v dt (the overlap at the last force evaluation);
    // bond: 200 increments of v dt.
    const Real delta = 200 * v * dt;
    const Real expect = kA_n * delta + 5e6 * (delta - v * dt);
    CHECK(ps.fx[p.I(1)] == Approx(expect).epsilon(1e-9));
  }
}

namespace {
// Relative rotation about `axis` (z: bending, x: twist) driven by opposite spins; returns the bond
// moment magnitude at the last intact step per unit relative rotation, and that moment.
struct Rot {
  Real stiffness = 0, last_moment = 0;
  BreakMode mode = BreakMode::none;
  Real step_increment = 0;
};
Rot drive_rotation(int axis, Real pre_tension) {
  const Real r = 1.5e-3, dt = 1e-6, w = 1.25;
  Pair p(dt, r, 0.0, 0.0);  // linear springs off: the pair carries the bond only
  p.bonds.add_parallel_bond(0, 1, case9_bond());
  auto& ps = p.sim.particles();
  if (pre_tension > 0) {  // pull to the given tension, then hold
    ps.vx[p.I(1)] = 1e-3;
    while (-p.bonds.fn_bar[0] + 3.183e12 * kA * 1e-3 * dt < pre_tension) p.sim.step();
    ps.vx[p.I(1)] = 0;
  }
  const Real fn_hold = p.bonds.fn_bar[0];
  Rot out;
  Real theta = 0;
  for (int s = 0; s < 20000 && p.bonds.n_intact() == 1; ++s) {
    (axis == 2 ? ps.wz : ps.wx)[p.I(0)] = -w;
    (axis == 2 ? ps.wz : ps.wx)[p.I(1)] = w;
    p.sim.step();
    if (p.bonds.n_intact() == 0) break;
    theta += 2 * w * dt;
    const Real m = axis == 2 ? std::fabs(p.bonds.ms_z[0]) : std::fabs(p.bonds.mn_bar[0]);
    out.stiffness = m / theta;
    out.last_moment = m;
    REQUIRE(p.bonds.fn_bar[0] == fn_hold);  // pure rotation: no normal increment
  }
  out.step_increment = 2 * w * dt * (axis == 2 ? 3.183e12 * kI : 3.183e12 * kJ);
  REQUIRE(p.bonds.breakage_log().size() == 1);
  out.mode = p.bonds.breakage_log()[0].mode;
  return out;
}
}  // namespace

TEST_CASE("bonds case 9: bending M = 2.5 theta, break at 0.0125 N m; torsion 5 theta, break at 0.025 N m",
          "[validation][bonds]") {
  const Real sigma_c = 15.915e6, R = 1e-3;
  const auto b = drive_rotation(2, 0);
  INFO("bending stiffness " << b.stiffness << " N m/rad, last intact M " << b.last_moment);
  CHECK(b.stiffness == Approx(3.183e12 * kI).epsilon(1e-9));
  CHECK(b.stiffness == Approx(2.5).epsilon(1e-4));
  CHECK(b.mode == BreakMode::bending);
  const Real m_b = sigma_c * kI / R;
  CHECK(m_b == Approx(0.0125).epsilon(1e-4));
  CHECK(b.last_moment < m_b);
  CHECK(b.last_moment > m_b - b.step_increment * 1.0001);  // broke within one step's increment
  const auto t = drive_rotation(0, 0);
  INFO("torsion stiffness " << t.stiffness << " N m/rad, last intact M " << t.last_moment);
  CHECK(t.stiffness == Approx(3.183e12 * kJ).epsilon(1e-9));
  CHECK(t.stiffness == Approx(5.0).epsilon(1e-4));
  CHECK(t.mode == BreakMode::twisting);
  const Real m_t = sigma_c * kJ / R;
  CHECK(m_t == Approx(0.025).epsilon(1e-4));
  CHECK(t.last_moment < m_t);
  CHECK(t.last_moment > m_t - t.step_increment * 1.0001);
}

TEST_CASE("bonds case 9: shear F = k̄_s A u, break at 50 N", "[validation][bonds]") {
  const Real r = 1.5e-3, dt = 1e-6, v = 1e-3;
  Pair p(dt, r, 0.0, 0.0);
  p.bonds.add_parallel_bond(0, 1, case9_bond());
  auto& ps = p.sim.particles();
  ps.vy[p.I(1)] = v;
  Real max_err = 0, last = 0;
  for (int s = 0; s < 7000; ++s) {
    p.sim.step();
    if (p.bonds.n_intact() == 0) break;
    const Real u = (s + 1) * v * dt;
    const Real fs = std::hypot(p.bonds.fs_x[0], p.bonds.fs_y[0], p.bonds.fs_z[0]);
    max_err = std::max(max_err, std::fabs(fs - 3.183e12 * kA * u) / (3.183e12 * kA * u));
    last = fs;
  }
  REQUIRE(p.bonds.breakage_log().size() == 1);
  CHECK(p.bonds.breakage_log()[0].mode == BreakMode::shear);
  INFO("shear stiffness error " << max_err << ", last intact " << last << " N");
  CHECK(max_err < 1e-4);  // the normal tilts by u/2r < 2e-3 rad: O((u/2r)^2) change of the increment
  const Real F_c = 15.915e6 * kA;
  CHECK(last < F_c);
  CHECK(last > F_c - 1e7 * v * dt * 1.01);
}

TEST_CASE("bonds case 9: tension + bending interaction line T/A + M R/I = sigma_c at 3 points", "[validation][bonds]") {
  const Real sigma_c = 15.915e6, R = 1e-3;
  for (Real frac : {0.25, 0.5, 0.75}) {
    const Real T = frac * sigma_c * kA;
    const auto b = drive_rotation(2, T);
    const Real m_pred = (sigma_c - T / kA) * kI / R;  // moment at failure on the interaction line
    INFO("T/(sigma_c A) = " << frac << ": last intact M " << b.last_moment << ", predicted " << m_pred);
    // The held tension lands within one axial increment (0.01 N = 2e-4 of 50 N) of T, i.e. the
    // predicted moment moves by < 2e-4 * 0.0125 / (1 - frac); the moment resolution is one step.
    CHECK(b.last_moment < m_pred + 1e-3 * m_pred);
    CHECK(b.last_moment > m_pred - b.step_increment - 1e-3 * m_pred);
    CHECK(b.mode == (frac > 0.5 ? BreakMode::tension : BreakMode::bending));
  }
}

namespace {
/// The tip load as an external force module (it runs after the bond store and adds to its forces).
struct TipLoad final : dem::core::ForceModule {
  Index tip;
  Real P;
  TipLoad(Index t, Real p) : tip(t), P(p) {}
  dem::core::ForceOrder order() const noexcept override { return dem::core::ForceOrder::external; }
  const char* name() const noexcept override { return "tip load"; }
  void compute(Simulation& sim) override {
    auto& ps = sim.particles();
    ps.ay[ps.index_of(tip)] += -P;
  }
};
}  // namespace

TEST_CASE("bonds case 9: cantilever chain tip deflection (discrete 1 %, Euler-Bernoulli 5 %)", "[validation][bonds]") {
  const int n_balls = 11, m = n_balls - 1;  // m bonds
  const Real r = 1.5e-3, P = 0.01;
  SimParams prm;
  prm.local_damping = 0.7;  // static equilibrium via PFC local damping
  prm.skin = 1e-4;
  Simulation sim(prm);
  BondStore bonds(sim);
  std::vector<ParticleSpec> v;
  for (int b = 0; b < n_balls; ++b) v.push_back(sphere(2 * r * b, 0, 0, r, 0.0, 0.0, 0.5));  // linear springs off
  v[0].flags = kFixedTranslation | kFixedRotation;                                           // clamped base
  sim.add_particles(v);
  const auto bp = case9_bond();
  REQUIRE(bonds.install_parallel_bonds(0, 0, 1e-9, bp) == static_cast<std::size_t>(m));
  TipLoad tl(static_cast<Index>(n_balls - 1), P);
  sim.add_force_module(tl);
  const Real dt_crit = sim.critical_timestep();
  INFO("critical dt with bonds " << dt_crit);
  REQUIRE(std::isfinite(dt_crit));  // the bond stiffness enters the estimate (no contacts here)
  sim.set_timestep(0.5 * dt_crit);
  auto& ps = sim.particles();
  Real sum_l2 = 0;
  for (int jb = 0; jb < m; ++jb) {
    const Real l = 2 * r * m - (2 * jb + 1) * r;  // bond j at x = (2j+1) r, load at x = 2 m r
    sum_l2 += l * l;
  }
  const Real kn_I = bp.k_n_bar * kI, ks_A = bp.k_s_bar * kA;
  const Real d_discrete = P * sum_l2 / kn_I + P * m / ks_A;
  const Real L = 2 * r * m, EI = kn_I * 2 * r;
  const Real d_eb = P * L * L * L / (3 * EI) + P * L / (ks_A * 2 * r);
  Real tip = 0, prev = 1;
  int steps = 0;
  for (; steps < 400000; steps += 5000) {
    sim.run(5000);
    tip = -ps.y[ps.index_of(n_balls - 1)];
    if (std::fabs(tip - prev) < 1e-7 * d_discrete) break;
    prev = tip;
  }
  const Real err_d = std::fabs(tip - d_discrete) / d_discrete, err_eb = std::fabs(tip - d_eb) / d_eb;
  INFO("tip " << tip << " m, discrete " << d_discrete << " (err " << err_d << "), Euler-Bernoulli " << d_eb << " (err "
              << err_eb << "), steps " << steps);
  CHECK(err_d < 0.01);   // exact to linear order; residual: geometric nonlinearity (delta/L)^2 and convergence
  CHECK(err_eb < 0.05);  // midpoint-rule discretisation: 1 - 1/(4 m^2) = 0.25 % for m = 10
  CHECK(bonds.n_intact() == static_cast<std::size_t>(m));
}

// ---------------------------------------------------------------------------------------------------
// §7.4: energy ledger across a breakage cascade (thread invariance: regression/test_bond_thread_invariance.cpp).

TEST_CASE("bonds: energy ledger closes (< 1 %) across a breakage cascade", "[validation][bonds][energy]") {
  SimParams prm;
  prm.dt = 1e-7;
  prm.skin = 2e-4;
  prm.local_damping = 0;  // undamped: kinetic + strain energy + friction + released = work in
  prm.track_energy = true;
  BondedCluster cl(prm, 5, 3e6, 0.0, 2e-3);
  // Impact: the cluster hits the bottom plane at 2 m/s (walls fixed: no wall work).
  auto& ps = cl.sim.particles();
  for (std::size_t i = 0; i < ps.size(); ++i) ps.vz[i] = -2.0;
  for (std::size_t i = 0; i < ps.size(); ++i) ps.z[i] += 0.2e-3;
  cl.sim.set_timestep(0.2 * cl.sim.critical_timestep());
  cl.sim.step();
  const Real e0 = cl.sim.energy().total();
  Real max_dev = 0, scale = 0;
  for (int s = 0; s < 20000; ++s) {
    cl.sim.step();
    const auto& e = cl.sim.energy();
    max_dev = std::max(max_dev, std::fabs(e.total() - e0));
    scale = std::max(scale, e.kinetic + e.elastic + e.elastic_bonds);
  }
  const auto& e = cl.sim.energy();
  INFO("broken " << cl.bonds.n_broken() << " of " << cl.bonds.size() << ", released " << e.released_bonds
                 << " J, friction " << e.dissipated_friction << " J, max |dE| " << max_dev << " J, scale " << scale
                 << " J (" << max_dev / scale * 100 << " %)");
  REQUIRE(cl.bonds.n_broken() >= 10);
  CHECK(e.released_bonds > 0);
  // 1 % of the energy scale: as test_energy.cpp (leap-frog shadow energy at 0.2 dt_crit, contacts
  // opening/closing); a missing term (released, bond work, friction) is O(10-100 %).
  CHECK(max_dev < 0.01 * scale);
}
