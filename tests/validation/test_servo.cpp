// docs/model.md §4.9 and §6 case 13: the servo-controlled platen. A top plane moving down onto a rigid
// (fixed) layer of balls is the ideal stiff packing: the wall's own contacts are all the stiffness,
// so the servo's error obeys a closed-form recurrence.
#include <catch2/catch.hpp>
#include <cmath>
#include <vector>
#include "dem/core/servo.hpp"
#include "support/scenes.hpp"

using namespace dem;
using namespace dem::core;
using namespace dem::test;

namespace {
constexpr Real kR = 1e-3, kKn = 1e7, kDt = 1e-7;
constexpr Real kArea = 1e-4;          // 5 x 5 balls of 2 mm: the platen's reference area [m^2]
constexpr Real kTarget = 1.23e5;      // [Pa]; not a multiple of the clamped step's 12.5 kPa
constexpr Real kSumK = 25 * kKn / 2;  // 25 contacts, series K = kn / 2 (wall kn = ball kn)

struct Platen {
  Simulation sim;
  std::size_t top = 0;
};
// 5 x 5 fixed balls at z = 0, a top plane (normal -z, into the sample) at gap `gap` above them.
Platen rigid_layer(Real gap) {
  Platen p{Simulation(exact_params(kDt))};
  std::vector<ParticleSpec> v;
  for (int i = 0; i < 5; ++i)
    for (int j = 0; j < 5; ++j) {
      auto s = sphere((i - 2) * 2 * kR, (j - 2) * 2 * kR, 0, kR, kKn, kKn);
      s.flags = kFixedTranslation | kFixedRotation;
      v.push_back(s);
    }
  p.sim.add_particles(v);
  p.top = p.sim.add_plane({0, 0, kR + gap}, {0, 0, -1}, kKn, kKn, 0.5, "top");
  return p;
}

struct Trace {
  std::vector<Real> sigma;  // wall stress after each step [Pa]
  std::vector<Real> v;      // inward velocity set after each step [m/s]
  int first_contact = -1;   // first step with a wall contact
};
// The explicit servo loop: step, read sigma = |F_z| / A, set the velocity from servo_velocity with
// sum_kn = wall_props.sum_k_n (fallback when 0); `compensate` feeds servo_stress_at_wall.
Trace run_servo(Platen& p, const ServoParams& sp, bool compensate, int n_steps) {
  Trace t;
  Real v_prev = 0;
  for (int k = 0; k < n_steps; ++k) {
    p.sim.step();
    const WallProps& wp = p.sim.wall_props(p.top);
    if (wp.n_contacts > 0 && t.first_contact < 0) t.first_contact = k;
    const Real sigma = std::fabs(wp.force[2]) / kArea;
    const Real s_now = compensate ? servo_stress_at_wall(sigma, v_prev, wp.sum_k_n, kDt, kArea) : sigma;
    const Real v = servo_velocity(kTarget, s_now, kArea, wp.sum_k_n, kDt, sp);
    p.sim.set_wall_velocity(p.top, {0, 0, -v});  // inward normal is -z
    v_prev = v;
    t.sigma.push_back(sigma);
    t.v.push_back(v);
  }
  return t;
}
// First step index after which |sigma - target| < tol target for good (-1 if never).
int settled_at(const std::vector<Real>& s, Real tol) {
  int at = -1;
  for (int k = static_cast<int>(s.size()) - 1; k >= 0 && std::fabs(s[k] / kTarget - 1) < tol; --k) at = k;
  return at;
}
Real max_of(const std::vector<Real>& s) {
  Real m = 0;
  for (Real x : s) m = std::max(m, x);
  return m;
}
}  // namespace

TEST_CASE("servo: servo_velocity gain, sign, clamp, fallback", "[servo]") {
  ServoParams sp;
  sp.gain_factor = 0.5, sp.v_max = 0.1, sp.fallback_k = 2e8;
  // v = alpha A (target - meas) / (sum_kn dt): 0.5 * 1e-4 * 1e3 / (1e8 * 1e-7) = 5e-3 m/s.
  CHECK(servo_velocity(2e3, 1e3, 1e-4, 1e8, 1e-7, sp) == Approx(5e-3).epsilon(1e-14));
  CHECK(servo_velocity(1e3, 2e3, 1e-4, 1e8, 1e-7, sp) == Approx(-5e-3).epsilon(1e-14));  // over target: retract
  CHECK(servo_velocity(1e9, 0, 1e-4, 1e8, 1e-7, sp) == 0.1);
  CHECK(servo_velocity(-1e9, 0, 1e-4, 1e8, 1e-7, sp) == -0.1);
  CHECK(servo_velocity(2e3, 1e3, 1e-4, 0, 1e-7, sp) == Approx(2.5e-3).epsilon(1e-14));  // fallback 2e8
  sp.fallback_k = 0;
  CHECK_THROWS_AS(servo_velocity(2e3, 1e3, 1e-4, 0, 1e-7, sp), InvalidInput);
  CHECK_THROWS_AS(servo_velocity(2e3, 1e3, 0, 1e8, 1e-7, sp), InvalidInput);
  CHECK(servo_stress_at_wall(1e3, 0.01, 1e8, 1e-7, 1e-4) == Approx(1e3 + 1e8 * 1e-9 / 1e-4).epsilon(1e-14));
  CHECK(servo_stress_at_wall(1e3, 0.01, 0, 1e-7, 1e-4) == 1e3);
}

TEST_CASE("servo: case 13, alpha 0.5 reaches the target on a stiff packing without overshoot", "[servo]") {
  ServoParams sp;
  sp.gain_factor = 0.5, sp.v_max = 0.1, sp.fallback_k = 25 * kKn;
  Platen p = rigid_layer(0);  // touching (U_n = 0: active, no force)
  const Trace t = run_servo(p, sp, true, 1000);
  const int at = settled_at(t.sigma, 0.01);
  CAPTURE(at, max_of(t.sigma) / kTarget);
  // Lag-compensated, the error obeys e_{k+1} = (1 - alpha) e_k once the clamp releases: monotone.
  // "No overshoot" up to rounding of the force sum (1e-9 relative).
  CHECK(max_of(t.sigma) <= kTarget * (1 + 1e-9));
  CHECK(at >= 0);
  CHECK(at < 1000);  // docs/model.md: within 1 % in < 1000 steps (measured: 15, 9 of them at v_max)
  CHECK(std::fabs(t.sigma.back() / kTarget - 1) < 1e-9);
  // Any alpha < 1 is monotone.
  sp.gain_factor = 0.9;
  Platen p9 = rigid_layer(0);
  const Trace t9 = run_servo(p9, sp, true, 1000);
  CHECK(max_of(t9.sigma) <= kTarget * (1 + 1e-9));
  CHECK(settled_at(t9.sigma, 0.01) >= 0);
}

TEST_CASE("servo: the read-after-step loop lags one wall move (why servo_stress_at_wall exists)", "[servo]") {
  // step() evaluates wall forces, then moves the wall: the force read after step k is one move old.
  // Without compensation the error obeys e_{k+1} = e_k - alpha e_{k-1}: with alpha = 0.5 and no clamp,
  // sigma/target = 0, 0, 1/2, 1, 5/4, 5/4, 9/8, 1, 15/16, ... (25 % overshoot). Exact for a rigid layer
  // (linear springs), so the tolerance is rounding (1e-9).
  ServoParams sp;
  sp.gain_factor = 0.5, sp.v_max = 10, sp.fallback_k = 25 * kKn;
  Platen p = rigid_layer(0);
  const Trace t = run_servo(p, sp, false, 40);
  std::vector<Real> e{1, 1};  // error / target after steps 0 and 1
  for (int k = 2; k < 40; ++k) e.push_back(e[k - 1] - 0.5 * e[k - 2]);
  for (int k = 0; k < 40; ++k) {
    CAPTURE(k, t.sigma[k] / kTarget, 1 - e[k]);
    CHECK(std::fabs(t.sigma[k] / kTarget - (1 - e[k])) < 1e-9);
  }
  CHECK(max_of(t.sigma) / kTarget == Approx(1.25).epsilon(1e-9));
  // With the compensation the same loop is the PFC recurrence e_{k+1} = (1 - alpha) e_k.
  Platen q = rigid_layer(0);
  const Trace tc = run_servo(q, sp, true, 40);
  for (int k = 2; k < 40; ++k) {
    CAPTURE(k);
    CHECK(std::fabs(tc.sigma[k] / kTarget - (1 - std::pow(0.5, k - 1))) < 1e-9);
  }
}

TEST_CASE("servo: alpha > 1 oscillates (warning test)", "[servo]") {
  // alpha = 1.9 (compensated, unclamped so the servo law alone acts): e_k = (-0.9)^k: 90 % overshoot
  // and an error that changes sign every step while it decays slowly.
  ServoParams sp;
  sp.gain_factor = 1.9, sp.v_max = 10, sp.fallback_k = 25 * kKn;
  Platen p = rigid_layer(0);
  const Trace t = run_servo(p, sp, true, 300);
  CAPTURE(max_of(t.sigma) / kTarget);
  CHECK(max_of(t.sigma) > 1.5 * kTarget);  // measured 1.90
  int alternations = 0;
  for (int k = 2; k < 30; ++k) alternations += (t.sigma[k] - kTarget) * (t.sigma[k - 1] - kTarget) < 0;
  CHECK(alternations >= 25);  // every step (28 pairs)
  // alpha = 2.5: |1 - alpha| > 1, the error grows until the velocity clamp bounds it: it never settles.
  sp.gain_factor = 2.5, sp.v_max = 0.1;
  Platen q = rigid_layer(0);
  const Trace t25 = run_servo(q, sp, true, 1000);
  CHECK(settled_at(t25.sigma, 0.01) < 0);
  int clamped = 0;
  for (std::size_t k = 900; k < 1000; ++k) clamped += std::fabs(t25.v[k]) == sp.v_max;
  CHECK(clamped == 100);  // a limit cycle at +-v_max
}

TEST_CASE("servo: no-contact fallback approaches at v_max, then converges", "[servo]") {
  ServoParams sp;
  sp.gain_factor = 0.5, sp.v_max = 0.1, sp.fallback_k = 25 * kKn;  // expected contacts x ball kn
  const Real gap = 5e-6;
  Platen p = rigid_layer(gap);
  const Trace t = run_servo(p, sp, true, 1600);
  // Closing 5 um at 0.1 m/s x 1e-7 s per step: first contact after ~500 steps.
  CAPTURE(t.first_contact);
  REQUIRE(t.first_contact > 0);
  CHECK(std::abs(t.first_contact - 500) <= 3);
  for (int k = 0; k < t.first_contact; ++k) CHECK(t.v[k] == sp.v_max);
  const int at = settled_at(t.sigma, 0.01);
  CAPTURE(at);
  CHECK(at >= 0);
  CHECK(at - t.first_contact < 1000);  // measured 13
  CHECK(max_of(t.sigma) <= kTarget * (1 + 1e-9));
  // Without a fallback stiffness a contact-free wall has no gain: an error, not a silent 0.
  sp.fallback_k = 0;
  Platen q = rigid_layer(gap);
  CHECK_THROWS_AS(run_servo(q, sp, true, 1), InvalidInput);
}

TEST_CASE("servo: ServoPlaten reproduces the explicit loop", "[servo]") {
  // Same arithmetic (its stress -F.n / A equals |F_z| / A for this plane): bitwise-identical traces.
  ServoParams sp;
  sp.gain_factor = 0.5, sp.v_max = 0.1, sp.fallback_k = 25 * kKn;
  Platen a = rigid_layer(1e-6), b = rigid_layer(1e-6);
  const Trace t = run_servo(a, sp, true, 300);
  ServoPlaten servo(b.top, sp);
  std::vector<Real> sig;
  for (int k = 0; k < 300; ++k) {
    b.sim.step();
    sig.push_back(servo.update(b.sim, kTarget, kArea));
    CHECK(servo.velocity() == t.v[k]);
  }
  CHECK(sig == t.sigma);
  CHECK(b.sim.wall(b.top).pz == a.sim.wall(a.top).pz);
}

TEST_CASE("servo: a free 5-layer column with local damping (compliant packing)", "[servo]") {
  // Free balls on a floor: the platen sees its contacts' K immediately but the column's series
  // stiffness (~1/6 of it) quasi-statically, and a stress wave bounces in the column. Compensated,
  // alpha = 0.5, local damping 0.7: measured overshoot 0.81 %, within 1 % for good after 235 steps.
  // Tolerances: overshoot < 2 % (the column's inertia, not the servo law; a rigid packing has none),
  // settled in < 1000 steps (case 13).
  SimParams prm = exact_params(kDt);
  prm.has_rotation = false;
  prm.local_damping = 0.7;
  Simulation sim(prm);
  const Real d = 2 * kR * (1 - 1e-9);
  std::vector<ParticleSpec> v;
  for (int l = 0; l < 5; ++l)
    for (int i = 0; i < 5; ++i)
      for (int j = 0; j < 5; ++j) v.push_back(sphere((i - 2) * d, (j - 2) * d, kR + l * d, kR, kKn, kKn));
  sim.add_particles(v);
  sim.add_plane({0, 0, 0}, {0, 0, 1}, kKn, kKn, 0.5, "floor");
  const std::size_t top = sim.add_plane({0, 0, 2 * kR + 4 * d}, {0, 0, -1}, kKn, kKn, 0.5, "top");
  ServoParams sp;
  sp.gain_factor = 0.5, sp.v_max = 0.1, sp.fallback_k = 25 * kKn;
  ServoPlaten servo(top, sp);
  std::vector<Real> sig;
  for (int k = 0; k < 1500; ++k) {
    sim.step();
    sig.push_back(servo.update(sim, kTarget, kArea));
  }
  const int at = settled_at(sig, 0.01);
  CAPTURE(at, max_of(sig) / kTarget);
  CHECK(at >= 0);
  CHECK(at < 1000);
  CHECK(max_of(sig) < 1.02 * kTarget);
  // Bottom platen carries the same load once settled (static equilibrium of the column).
  CHECK(std::fabs(sim.wall_props(0).force[2]) / kArea == Approx(kTarget).epsilon(0.01));
}
