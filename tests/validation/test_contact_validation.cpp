// docs/model.md §6 cases 1-7 and 20-22: impact, restitution (viscous, local damping), free flight, sliding to
// rolling, shear spring and slip plateau, objectivity; Hertz impact, Tsuji restitution, rolling
// resistance. Each against its closed form.
#include <catch2/catch.hpp>
#include <cmath>
#include "support/scenes.hpp"

using namespace dem;
using namespace dem::test;

namespace {
struct Impact {
  Real duration = 0, peak_overlap = 0, restitution = 0;
};
// Head-on impact of two spheres (radius r) along x at relative speed v_rel; rotation irrelevant.
Impact two_sphere_impact(Real kn_a, Real kn_b, Real dt, Real v_rel, bool viscous = false, Real beta = 0) {
  SimParams p = exact_params(dt);
  p.has_rotation = false;
  p.has_viscous = viscous;
  p.beta_n = beta;
  Simulation sim(p);
  const Real r = 1.5e-3;
  std::vector<ParticleSpec> v{sphere(0, 0, 0, r, kn_a, kn_a), sphere(2 * r + 1e-6, 0, 0, r, kn_b, kn_b)};
  sim.add_particles(v);
  auto& ps = sim.particles();
  ps.vx[ps.index_of(0)] = 0.5 * v_rel;
  ps.vx[ps.index_of(1)] = -0.5 * v_rel;
  Impact out;
  int steps_in_contact = 0;
  bool was_in = false, done = false;
  for (int s = 0; s < 200000 && !done; ++s) {
    sim.step();
    const Real u = sim.pairs().size() ? sim.pairs().overlap[0] : -1;
    if (u >= 0) {
      ++steps_in_contact;
      out.peak_overlap = std::max(out.peak_overlap, u);
      was_in = true;
    } else if (was_in) {
      done = true;
    }
  }
  out.duration = steps_in_contact * dt;
  out.restitution = (ps.vx[ps.index_of(1)] - ps.vx[ps.index_of(0)]) / v_rel;
  return out;
}
}  // namespace

TEST_CASE("case 1: two-sphere normal impact, undamped linear", "[validation][contact]") {
  const Real r = 1.5e-3, m = sphere_mass(r), m_eff = 0.5 * m;
  SECTION("equal stiffness: t_c = pi sqrt(m_eff/K), delta_max = v sqrt(m_eff/K), e = 1") {
    const Real K = 5e6;  // series rule: 1e7 and 1e7
    const Real tc = std::numbers::pi * std::sqrt(m_eff / K);
    CHECK(tc == Approx(6.08e-6).epsilon(2e-3));  // the worked example of docs/model.md
    const auto res = two_sphere_impact(1e7, 1e7, tc / 400, 0.1);
    // Tolerance 1 %: contact start/end are resolved to one step (1/400 of t_c).
    CHECK(res.duration == Approx(tc).epsilon(0.01));
    CHECK(res.peak_overlap == Approx(0.1 * std::sqrt(m_eff / K)).epsilon(0.01));
    CHECK(res.peak_overlap == Approx(1.94e-7).epsilon(0.01));
    CHECK(res.restitution == Approx(1.0).epsilon(0.01));
  }
  SECTION("unequal stiffness uses the series rule") {
    const Real K = 1e7 * 3e7 / 4e7;
    const Real tc = std::numbers::pi * std::sqrt(m_eff / K);
    const auto res = two_sphere_impact(1e7, 3e7, tc / 400, 0.1);
    CHECK(res.duration == Approx(tc).epsilon(0.01));
    CHECK(res.restitution == Approx(1.0).epsilon(0.01));
  }
}

TEST_CASE("case 2: restitution with viscous damping, e = exp(-pi beta / sqrt(1 - beta^2))", "[validation][contact]") {
  const Real m_eff = 0.5 * sphere_mass(1.5e-3), K = 5e6;
  const Real tc = std::numbers::pi * std::sqrt(m_eff / K);
  for (Real beta : {0.1, 0.5}) {
    const Real e = std::exp(-std::numbers::pi * beta / std::sqrt(1 - beta * beta));
    const auto res = two_sphere_impact(1e7, 1e7, tc / 1000, 0.1, true, beta);
    INFO("beta = " << beta);
    CHECK(res.restitution == Approx(e).epsilon(0.01));  // 1 %: one-step resolution of separation
  }
  CHECK(std::exp(-std::numbers::pi * 0.1 / std::sqrt(0.99)) == Approx(0.729).epsilon(1e-3));
  CHECK(std::exp(-std::numbers::pi * 0.5 / std::sqrt(0.75)) == Approx(0.163).epsilon(2e-3));
}

TEST_CASE("case 3: local damping restitution sqrt((1-a)/(1+a)) = 0.420 at a = 0.7", "[validation][damping]") {
  const Real r = 1.5e-3, m = sphere_mass(r);
  const Real K = 1e7 * 1e8 / (1e7 + 1e8);
  const Real dt = std::numbers::pi * std::sqrt(m / K) / 1000;
  SimParams p = exact_params(dt);
  p.local_damping = 0.7;
  p.has_rotation = false;
  Simulation sim(p);
  std::vector<ParticleSpec> v{sphere(0, 0, r + 1e-6, r)};
  sim.add_particles(v);
  sim.add_plane({0, 0, 0}, {0, 0, 1}, 1e8, 1e8, 0.0);
  auto& ps = sim.particles();
  ps.vz[0] = -0.1;
  bool in = false;
  for (int s = 0; s < 100000; ++s) {
    sim.step();
    const bool now = sim.wall_contacts().size() && sim.wall_contacts().overlap[0] >= 0;
    if (in && !now) break;
    in = in || now;
  }
  // 2 %: the result depends on dt through the sign switch at maximum compression.
  CHECK(ps.vz[0] / 0.1 == Approx(std::sqrt(0.3 / 1.7)).epsilon(0.02));
  CHECK(std::sqrt(0.3 / 1.7) == Approx(0.420).epsilon(1e-3));
}

TEST_CASE("case 4: free flight under constant force is exact for leap-frog", "[validation][integrate]") {
  const Real dt = 1e-4, g = -9.81, v0 = 1.5;
  SimParams p = exact_params(dt);
  p.gravity = {0, 0, g};
  Simulation sim(p);
  std::vector<ParticleSpec> v{sphere(0, 0, 1.0, 0.001)};
  sim.add_particles(v);
  auto& ps = sim.particles();
  ps.vz[0] = v0 - 0.5 * g * dt;  // v(-dt/2)
  ps.vx[0] = 0.25;
  const int n = 5000;
  sim.run(n);
  const Real t = n * dt;
  // Round-off only: 5000 additions of O(1) numbers, so 1e-12 relative.
  CHECK(ps.z[0] == Approx(1.0 + v0 * t + 0.5 * g * t * t).epsilon(1e-12));
  CHECK(ps.x[0] == Approx(0.25 * t).epsilon(1e-12));
  CHECK(ps.vz[0] == Approx(v0 + g * (t - 0.5 * dt)).epsilon(1e-12));
}

namespace {
struct Slide {
  Real t_roll = -1, v_roll = 0, decel = 0;
};
Slide slide_on_wall(bool lock_rotation, Real mu, Real v0) {
  const Real r = 2e-3, g = 100.0;  // strong gravity: the normal force N = m g
  const Real m = sphere_mass(r);
  const Real kn = 1e7, K = 0.5 * kn;  // ball 1e7 with wall 1e7 in series
  const Real dt = 0.02 * std::sqrt(m / K);
  SimParams p = exact_params(dt);
  p.gravity = {0, 0, -g};
  Simulation sim(p);
  auto s = sphere(0, 0, r - m * g / K, r, kn, kn, mu);  // start at the static overlap
  if (lock_rotation) s.flags = kFixedRotation;
  std::vector<ParticleSpec> v{s};
  sim.add_particles(v);
  sim.add_plane({0, 0, 0}, {0, 0, 1}, kn, kn, mu);
  auto& ps = sim.particles();
  ps.vx[0] = v0;
  Slide out;
  const Real t_end = 3 * 2 * v0 / (7 * mu * g);
  const auto n = static_cast<int>(t_end / dt);
  Real v_prev = v0;
  for (int k = 0; k < n; ++k) {
    sim.step();
    // Contact-point slip velocity v - omega x r (omega_y > 0 for rolling in +x).
    const Real slip = ps.vx[0] - ps.wy[0] * r;
    if (!lock_rotation && out.t_roll < 0 && slip <= 1e-3 * v0) {
      out.t_roll = sim.time();
      out.v_roll = ps.vx[0];
    }
    if (k == n / 20) v_prev = ps.vx[0];
    if (k == n / 10) out.decel = (v_prev - ps.vx[0]) / ((n / 10 - n / 20) * dt);
  }
  return out;
}
}  // namespace

TEST_CASE("case 5: sliding sphere starts rolling at 5/7 v0 after 2 v0 / (7 mu g)", "[validation][friction]") {
  const Real mu = 0.3, v0 = 0.5, g = 100.0;
  const auto free_ball = slide_on_wall(false, mu, v0);
  // 2 %: the shear-spring transient at the start and the slip threshold (1e-3 v0) at the end.
  CHECK(free_ball.v_roll == Approx(5.0 / 7.0 * v0).epsilon(0.02));
  CHECK(free_ball.t_roll == Approx(2 * v0 / (7 * mu * g)).epsilon(0.02));
  CHECK(free_ball.decel == Approx(mu * g).epsilon(0.02));
  const auto locked = slide_on_wall(true, mu, v0);
  CHECK(locked.decel == Approx(mu * g).epsilon(0.02));  // a = -mu N / m while slipping
}

TEST_CASE("case 6: elastic shear spring F = K_s u, slip plateau exactly mu F_n, unloading at K_s",
          "[validation][friction]") {
  const Real r = 1e-3, kn = 2e7, ks = 1e7, mu = 0.4, u_n = 1e-6, v = 0.01, dt = 1e-6;
  SimParams p = exact_params(dt);
  Simulation sim(p);
  auto s = sphere(0, 0, r - u_n, r, kn, ks, mu);
  s.flags = kFixedTranslation | kFixedRotation;  // the ball is held; the wall is dragged under it
  std::vector<ParticleSpec> vs{s};
  sim.add_particles(vs);
  sim.add_plane({0, 0, 0}, {0, 0, 1}, kn, ks, mu);
  sim.set_wall_velocity(0, {v, 0, 0});
  const Real Kn = 0.5 * kn, Ks = 0.5 * ks, fn = Kn * u_n;
  auto& ps = sim.particles();
  const int n_elastic = 3;  // u = 3e-8 m: K_s u = 0.15 N < mu F_n = 4 N
  sim.run(n_elastic);
  CHECK(ps.fx[0] == Approx(Ks * v * dt * n_elastic).epsilon(1e-12));
  CHECK(ps.fz[0] == Approx(fn).epsilon(1e-9));  // wall moves in its own plane: overlap constant
  sim.run(200);                                 // u = 2e-6 m: far past slip
  CHECK(ps.fx[0] == Approx(mu * fn).epsilon(1e-12));
  sim.set_wall_velocity(0, {-v, 0, 0});
  sim.run(10);  // unloading: elastic again, slope K_s
  CHECK(ps.fx[0] == Approx(mu * fn - Ks * v * dt * 10).epsilon(1e-10));
}

namespace {
// Rotates a contacting pair rigidly about `axis` through the origin by 90 degrees in n steps.
// The pair is driven kinematically with leap-frog timing: before step k the centres are placed on
// the circle at angle k theta and given the chord velocity of the interval (k-1, k); the spin is
// sin(theta)/dt, the chord's tangential part, which makes the discrete relative slip of a rigid
// rotation exactly zero (with omega = theta/dt the incremental scheme itself creates an O(theta^2)
// slip per step, a discretisation error, not a frame effect). The pair axis is put exactly on the x
// axis after the shear force is built, so the rotation about z turns n in its plane and the rotation
// about x is a pure twist about n. Returns max relative change of |F| and |M| and the angle between
// F and the rigidly rotated initial force.
struct Objectivity {
  Real d_force = 0, d_moment = 0, angle_err = 0;
};
Objectivity rotate_pair(int axis) {
  const Real r = 1.5e-3, dt = 1e-6;
  SimParams p = exact_params(dt);
  Simulation sim(p);
  std::vector<ParticleSpec> v{sphere(-r + 5e-7, 0, 0, r, 1e7, 1e7, 0.5), sphere(r - 5e-7, 0, 0, r, 1e7, 1e7, 0.5)};
  v[0].flags = v[1].flags = kFixedTranslation | kFixedRotation;  // kinematically driven
  sim.add_particles(v);
  auto& ps = sim.particles();
  // Particles are addressed by id: neighbour rebuilds may re-sort the store.
  auto I = [&](Index id) { return static_cast<std::size_t>(ps.index_of(id)); };
  // Build a general 3-D shear force: slide particle 1 along y and z for a few steps (below slip).
  ps.vy[I(1)] = 0.01, ps.vz[I(1)] = 0.004;
  sim.run(5);
  ps.vy[I(1)] = ps.vz[I(1)] = 0;
  ps.y[I(1)] = ps.z[I(1)] = 0;  // back onto the x axis (moves no history: slip comes from velocities)
  sim.run(2);
  const Real fx0 = ps.fx[I(1)], fy0 = ps.fy[I(1)], fz0 = ps.fz[I(1)];
  const Real f0 = std::sqrt(fx0 * fx0 + fy0 * fy0 + fz0 * fz0);
  const Real m0 = std::sqrt(ps.tx[I(1)] * ps.tx[I(1)] + ps.ty[I(1)] * ps.ty[I(1)] + ps.tz[I(1)] * ps.tz[I(1)]);
  REQUIRE(std::hypot(fy0, fz0) > 0.05 * f0);  // a real shear force is carried
  const int n = 1000;
  const Real theta = 0.5 * std::numbers::pi / n;
  const Real x_start[2][3] = {{ps.x[I(0)], ps.y[I(0)], ps.z[I(0)]}, {ps.x[I(1)], ps.y[I(1)], ps.z[I(1)]}};
  auto rotated = [&](const Real* q, Real ang, Real* out) {
    const Real c = std::cos(ang), s = std::sin(ang);
    if (axis == 2) out[0] = c * q[0] - s * q[1], out[1] = s * q[0] + c * q[1], out[2] = q[2];
    else out[0] = q[0], out[1] = c * q[1] - s * q[2], out[2] = s * q[1] + c * q[2];
  };
  Objectivity out;
  for (int k = 1; k <= n; ++k) {
    for (Index b = 0; b < 2; ++b) {
      Real now[3], before[3];
      rotated(x_start[b], k * theta, now);
      rotated(x_start[b], (k - 1) * theta, before);
      const std::size_t i = I(b);
      ps.x[i] = now[0], ps.y[i] = now[1], ps.z[i] = now[2];
      ps.vx[i] = (now[0] - before[0]) / dt, ps.vy[i] = (now[1] - before[1]) / dt, ps.vz[i] = (now[2] - before[2]) / dt;
      const Real w = std::sin(theta) / dt;
      ps.wx[i] = axis == 0 ? w : 0, ps.wy[i] = 0, ps.wz[i] = axis == 2 ? w : 0;
    }
    sim.step();  // forces at rotation k theta
    const std::size_t j = I(1);
    const Real f = std::sqrt(ps.fx[j] * ps.fx[j] + ps.fy[j] * ps.fy[j] + ps.fz[j] * ps.fz[j]);
    const Real m = std::sqrt(ps.tx[j] * ps.tx[j] + ps.ty[j] * ps.ty[j] + ps.tz[j] * ps.tz[j]);
    out.d_force = std::max(out.d_force, std::fabs(f - f0) / f0);
    out.d_moment = std::max(out.d_moment, std::fabs(m - m0) / m0);
  }
  const Real f_init[3] = {fx0, fy0, fz0};
  Real e[3];
  rotated(f_init, n * theta, e);
  const Real cosang = (e[0] * ps.fx[I(1)] + e[1] * ps.fy[I(1)] + e[2] * ps.fz[I(1)]) / (f0 * f0);
  out.angle_err = std::acos(std::min(Real(1), cosang));
  return out;
}
}  // namespace

TEST_CASE("case 7: objectivity under rigid rotation (90 deg / 1000 steps) and translation", "[validation][contact]") {
  for (int axis : {2, 0}) {
    const auto o = rotate_pair(axis);
    INFO("axis " << axis << ": dF " << o.d_force << " dM " << o.d_moment << " angle " << o.angle_err);
    CHECK(o.d_force < 1e-6);
    CHECK(o.d_moment < 1e-6);
    CHECK(o.angle_err < 1e-5);  // the force turned with the pair (to 1e-5 rad)
  }
  // Constant-velocity translation: no force changes.
  const Real dt = 1e-6, r = 1.5e-3;
  Simulation sim(exact_params(dt));
  std::vector<ParticleSpec> v{sphere(-r + 5e-7, 0, 0, r), sphere(r - 5e-7, 0, 0, r)};
  v[0].flags = v[1].flags = kFixedTranslation | kFixedRotation;
  sim.add_particles(v);
  auto& ps = sim.particles();
  ps.vy[1] = 0.01;
  sim.run(5);
  sim.particles().vy[1] = 0;
  sim.run(1);
  const Real fx = ps.fx[1], fy = ps.fy[1];
  for (std::size_t i = 0; i < 2; ++i) ps.vx[i] = 0.3, ps.vy[i] = -0.2, ps.vz[i] = 0.1;
  sim.run(1000);
  CHECK(ps.fx[1] == Approx(fx).epsilon(1e-9));  // round-off in the moving positions only
  CHECK(ps.fy[1] == Approx(fy).epsilon(1e-9));
}

TEST_CASE("sealed platen: a disc is an infinite plane for its plane group only (platens.seal)",
          "[validation][contact][wall]") {
  // Disc of radius R at z = 0 facing +z. Three held balls pressed u_n into the face plane: one inside
  // the rim, two outside it (centre 2r beyond the rim: out of reach of the rim circle, distance
  // sqrt(4 r^2 + (r - u_n)^2) > r). Plane group 0 sees the face everywhere, F_z = K u_n exactly, with
  // K = kn/2 (ball and wall in series); group 1 sees the disc: no contact outside the rim.
  const Real r = 1e-3, R = 0.01, kn = 2e7, u_n = 1e-6, K = 0.5 * kn;
  Simulation sim(exact_params(1e-6));
  auto inside = sphere(0, 0, r - u_n, r, kn, kn, 0), out0 = sphere(R + 2 * r, 0, r - u_n, r, kn, kn, 0);
  auto out1 = sphere(0, -(R + 2 * r), r - u_n, r, kn, kn, 0);
  for (auto* s : {&inside, &out0, &out1}) s->flags = kFixedTranslation | kFixedRotation;
  out1.group = 1;
  std::vector<ParticleSpec> vs{inside, out0, out1};
  sim.add_particles(vs, /*is_sortable=*/false);
  const std::size_t w = sim.add_disc({0, 0, 0}, {0, 0, 1}, R, kn, kn, 0);
  auto& ps = sim.particles();
  sim.run(1);
  CHECK(ps.fz[0] == Approx(K * u_n).epsilon(1e-9));
  CHECK(ps.fz[1] == 0.0);  // default: the disc for everyone
  CHECK(ps.fz[2] == 0.0);
  sim.set_wall_plane_group(w, 0);
  sim.run(1);
  CHECK(ps.fz[0] == Approx(K * u_n).epsilon(1e-9));
  CHECK(ps.fz[1] == Approx(K * u_n).epsilon(1e-9));  // sealed: the face plane outside the rim
  CHECK(ps.fx[1] == 0.0);
  CHECK(ps.fz[2] == 0.0);  // another group still sees the disc
  CHECK_THROWS_WITH(sim.set_wall_plane_group(w, 300), Catch::Contains("allowed: -1..255"));
  const std::size_t pl = sim.add_plane({0, 0, -1}, {0, 0, 1}, kn, kn, 0);
  CHECK_THROWS_WITH(sim.set_wall_plane_group(pl, 0), Catch::Contains("not a disc"));
}

TEST_CASE("set_wall_material: a wall's friction and stiffness take effect at the next step",
          "[validation][contact][wall]") {
  // case 6's held ball on a dragged plane, far past slip: the plateau is min(mu_ball, mu_wall) F_n,
  // with F_n from the series stiffness; a new wall material changes both (mu 0.4 -> 0.2, kn -> 3 kn).
  const Real r = 1e-3, kn = 2e7, ks = 1e7, u_n = 1e-6, v = 0.01;
  Simulation sim(exact_params(1e-6));
  auto s = sphere(0, 0, r - u_n, r, kn, ks, 0.4);
  s.flags = kFixedTranslation | kFixedRotation;
  std::vector<ParticleSpec> vs{s};
  sim.add_particles(vs);
  const std::size_t w = sim.add_plane({0, 0, 0}, {0, 0, 1}, kn, ks, 0.4);
  sim.set_wall_velocity(w, {v, 0, 0});
  auto& ps = sim.particles();
  sim.run(300);
  CHECK(ps.fx[0] == Approx(0.4 * 0.5 * kn * u_n).epsilon(1e-12));
  sim.set_wall_material(w, 3 * kn, ks, 0.2);
  sim.run(300);
  const Real Kn = kn * 3 * kn / (kn + 3 * kn);
  CHECK(ps.fz[0] == Approx(Kn * u_n).epsilon(1e-9));
  CHECK(ps.fx[0] == Approx(0.2 * Kn * u_n).epsilon(1e-12));
  CHECK_THROWS_WITH(sim.set_wall_material(w, kn, ks, -1), Catch::Contains("mu"));
  CHECK_THROWS_WITH(sim.set_wall_material(7, kn, ks, 0), Catch::Contains("no wall"));
}

// --- Hertz-Mindlin (docs/model.md §4.14) and rolling resistance (§4.15) ----------------------------
namespace {
constexpr Real kE = 70e9, kNu = 0.3;                  // glass-like
Real e_star() { return kE / (2 * (1 - kNu * kNu)); }  // two bodies of the scene's material
SimParams hertz_params(Real dt, Real restitution = 1) {
  SimParams p = exact_params(dt);
  p.contact_law = ContactLawKind::hertz_mindlin;
  p.hertz_mindlin = {kE, kNu, restitution};
  p.has_viscous = restitution < 1;
  return p;
}
/// The Hertz impact of m* and R* at speed v: k = 4/3 E* sqrt(R*), delta_max = (5 m* v^2 / (4 k))^(2/5),
/// t_c = 2 (delta_max / v) int_0^1 dx / sqrt(1 - x^(5/2)) = 2 (delta_max / v) (2/5) B(2/5, 1/2).
struct HertzTheory {
  Real t_c, f_max;
};
HertzTheory hertz_theory(Real m_eff, Real r_eff, Real v) {
  const Real k = 4.0 / 3.0 * e_star() * std::sqrt(r_eff);
  const Real d_max = std::pow(5 * m_eff * v * v / (4 * k), 0.4);
  const Real integral = 0.4 * std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9);
  return {2 * d_max / v * integral, k * std::pow(d_max, 1.5)};
}
struct HertzImpact {
  Real duration = 0, peak_force = 0, restitution = 0, energy_error = 0;
};
/// Head-on impact at relative speed v of spheres r_a, r_b (zero total momentum), or of sphere r_a on
/// a plane (r_b = 0). The contact duration counts the steps with U_n >= 0.
HertzImpact hertz_impact(Real r_a, Real r_b, Real v, Real dt, Real restitution = 1) {
  SimParams p = hertz_params(dt, restitution);
  p.has_rotation = false;
  p.track_energy = true;
  Simulation sim(p);
  std::vector<ParticleSpec> s{sphere(0, 0, r_b > 0 ? 0 : r_a + 1e-7, r_a)};
  if (r_b > 0) s.push_back(sphere(r_a + r_b + 1e-7, 0, 0, r_b));
  sim.add_particles(s);
  if (r_b == 0) sim.add_plane({0, 0, 0}, {0, 0, 1}, 1e8, 1e8, 0.5);
  auto& ps = sim.particles();
  const Real m_a = sphere_mass(r_a), m_b = r_b > 0 ? sphere_mass(r_b) : 0;
  if (r_b > 0) {
    ps.vx[ps.index_of(0)] = v * m_b / (m_a + m_b);
    ps.vx[ps.index_of(1)] = -v * m_a / (m_a + m_b);
  } else {
    ps.vz[0] = -v;
  }
  const Real e0 = 0.5 * m_a * (r_b > 0 ? std::pow(v * m_b / (m_a + m_b), 2) : v * v) +
                  (r_b > 0 ? 0.5 * m_b * std::pow(v * m_a / (m_a + m_b), 2) : 0.0);
  HertzImpact out;
  int in_contact = 0;
  bool was_in = false;
  for (int step = 0; step < 1000000; ++step) {
    sim.step();
    const Real u = r_b > 0 ? (sim.pairs().size() ? sim.pairs().overlap[0] : -1)
                           : (sim.wall_contacts().size() ? sim.wall_contacts().overlap[0] : -1);
    if (u >= 0) {
      ++in_contact, was_in = true;
      const Real f = r_b > 0 ? std::fabs(sim.pairs().f_x[0]) : std::fabs(sim.wall_contacts().f_z[0]);
      out.peak_force = std::max(out.peak_force, f);
      if (restitution == 1) out.energy_error = std::max(out.energy_error, std::fabs(sim.energy().total() - e0) / e0);
    } else if (was_in) {
      break;
    }
  }
  out.duration = in_contact * dt;
  out.restitution = r_b > 0 ? (ps.vx[ps.index_of(1)] - ps.vx[ps.index_of(0)]) / v : ps.vz[0] / v;
  return out;
}
}  // namespace

TEST_CASE("case 20: Hertz impact: duration t_c = 2.87 (m*^2 / (R* E*^2 v))^(1/5) and peak force within 1 %",
          "[validation][contact][hertz]") {
  // 2.87 is 2 (2/5) B(2/5, 1/2) (15/16)^(2/5) = 2.868 (checked here); the test uses the exact value.
  const Real coeff = 2 * 0.4 * std::tgamma(0.4) * std::tgamma(0.5) / std::tgamma(0.9) * std::pow(15.0 / 16.0, 0.4);
  CHECK(coeff == Approx(2.87).epsilon(1e-3));
  struct Case {
    const char* what;
    Real r_a, r_b, v;
  };
  for (const Case& c : {Case{"equal spheres", 1.5e-3, 1.5e-3, 0.1}, Case{"unequal spheres (R*, m*)", 1e-3, 2e-3, 0.5},
                        Case{"sphere on a plane (R* = R, m* = m)", 1.5e-3, 0, 0.2}}) {
    const Real m_a = sphere_mass(c.r_a), m_b = c.r_b > 0 ? sphere_mass(c.r_b) : 0;
    const Real m_eff = c.r_b > 0 ? m_a * m_b / (m_a + m_b) : m_a,
               r_eff = c.r_b > 0 ? c.r_a * c.r_b / (c.r_a + c.r_b) : c.r_a;
    const HertzTheory th = hertz_theory(m_eff, r_eff, c.v);
    CHECK(th.t_c == Approx(coeff * std::pow(m_eff * m_eff / (r_eff * e_star() * e_star() * c.v), 0.2)).epsilon(1e-12));
    const HertzImpact res = hertz_impact(c.r_a, c.r_b, c.v, th.t_c / 2000);
    const Real err_t = res.duration / th.t_c - 1, err_f = res.peak_force / th.f_max - 1;
    INFO(c.what << ": t_c = " << th.t_c << " s, duration error " << 100 * err_t << " %; F_max = " << th.f_max
                << " N, peak force error " << 100 * err_f << " %; restitution " << res.restitution
                << ", max energy error " << res.energy_error);
    // 1 %: the brief's bound; contact start and end are resolved to one step (t_c / 2000).
    CHECK(std::fabs(err_t) < 0.01);
    CHECK(std::fabs(err_f) < 0.01);
    CHECK(res.restitution == Approx(1.0).epsilon(1e-3));  // undamped: elastic
    CHECK(res.energy_error < 1e-4);  // the elastic energy 2/5 F_n U_n closes the ledger (leap-frog O(dt^2))
  }
}

TEST_CASE("case 21: Hertz-Mindlin with Tsuji damping: restitution e at every impact speed",
          "[validation][contact][hertz]") {
  // Tsuji's gamma ~ sqrt(m* S_n) ~ U_n^{1/4} makes the Hertzian restitution independent of the speed,
  // and with the factor 2 sqrt(5/6) of beta(e) = ln e / sqrt(ln^2 e + pi^2) it is e itself to within
  // 3e-4 (measured: 0.29992, 0.49997, 0.79999 for e = 0.3, 0.5, 0.8 at 0.02 m/s).
  for (Real e : {0.3, 0.5, 0.8}) {
    const Real r = 1.5e-3, m_eff = 0.5 * sphere_mass(r), r_eff = 0.5 * r;
    const auto slow = hertz_impact(r, r, 0.02, hertz_theory(m_eff, r_eff, 0.02).t_c / 2000, e);
    const auto fast = hertz_impact(r, r, 2.0, hertz_theory(m_eff, r_eff, 2.0).t_c / 2000, e);
    INFO("e = " << e << ": measured " << slow.restitution << " at 0.02 m/s, " << fast.restitution << " at 2 m/s");
    CHECK(fast.restitution == Approx(slow.restitution).epsilon(2e-3));  // 2e-3: one step of t_c / 2000
    CHECK(slow.restitution == Approx(e).epsilon(1e-3));
  }
}

namespace {
struct Roll {
  Real decel = 0, decel_theory = 0, t_stop = -1, t_stop_theory = 0, v_end = 0, w_end = 0, energy_error = 0;
};
/// A sphere rolling without slip on a plane under gravity g, with rolling resistance mu_r (type C):
/// in the plastic regime the torque mu_r R F_n opposes the spin, so a = mu_r R m g l / (I + m l^2)
/// (= 5/7 mu_r g for l = R, l = R - U_n/2 the lever arm), and the sphere stops at v0 / a; then the
/// elastic rolling spring and its dashpot hold it.
Roll roll_on_plane(ContactLawKind law, Real mu_r, Real v0) {
  const Real r = 2e-3, g = 100.0, m = sphere_mass(r), inertia = 0.4 * m * r * r, kn = 1e7;
  Real u_static = 0, k_tan = 0;
  if (law == ContactLawKind::linear) {
    u_static = m * g / (0.5 * kn), k_tan = 0.5 * kn;
  } else {
    const Real k = 4.0 / 3.0 * e_star() * std::sqrt(r);
    u_static = std::pow(m * g / k, 2.0 / 3.0), k_tan = 1.5 * k * std::sqrt(u_static);
  }
  const Real dt = 0.02 * std::sqrt(m / k_tan);
  SimParams p = law == ContactLawKind::linear ? exact_params(dt) : hertz_params(dt);
  p.gravity = {0, 0, -g};
  p.track_energy = true;
  p.rolling = {mu_r, 0.3};
  Simulation sim(p);
  std::vector<ParticleSpec> v{sphere(0, 0, r - u_static, r, kn, kn, 0.5)};
  sim.add_particles(v);
  sim.add_plane({0, 0, 0}, {0, 0, 1}, kn, kn, 0.5);
  auto& ps = sim.particles();
  const Real l = r - 0.5 * u_static;
  ps.vx[0] = v0, ps.wy[0] = v0 / l;  // rolling without slip: v - w l = 0
  Roll out;
  out.decel_theory = mu_r * r * m * g * l / (inertia + m * l * l);
  out.t_stop_theory = mu_r > 0 ? v0 / out.decel_theory : 1e-3;
  const Real e0 = 0.5 * m * v0 * v0 + 0.5 * inertia * ps.wy[0] * ps.wy[0];
  const auto n = static_cast<int>(2 * out.t_stop_theory / dt);
  Real v1 = 0;
  const int k1 = n / 8, k2 = 3 * n / 8;  // the plastic phase: 0.25 and 0.75 of t_stop
  for (int k = 1; k <= n; ++k) {
    sim.step();
    if (k == k1) v1 = ps.vx[0];
    if (k == k2) out.decel = (v1 - ps.vx[0]) / ((k2 - k1) * dt);
    if (out.t_stop < 0 && ps.vx[0] <= 0) out.t_stop = sim.time();
  }
  out.v_end = std::fabs(ps.vx[0]), out.w_end = std::fabs(ps.wy[0]) * r;
  out.energy_error = std::fabs(sim.energy().total() - e0) / e0;
  return out;
}
}  // namespace

TEST_CASE("case 22: rolling resistance (Ai et al. type C): a rolling sphere decelerates at 5/7 mu_r g and stops",
          "[validation][contact][rolling]") {
  const Real v0 = 0.1;
  for (ContactLawKind law : {ContactLawKind::linear, ContactLawKind::hertz_mindlin}) {
    const Roll res = roll_on_plane(law, 0.05, v0);
    const Real err_a = res.decel / res.decel_theory - 1, err_t = res.t_stop / res.t_stop_theory - 1;
    INFO(contact_law_name(law) << ": deceleration " << res.decel << " m/s^2 (theory " << res.decel_theory
                               << ", 5/7 mu_r g = " << 5.0 / 7.0 * 0.05 * 100 << "), error " << 100 * err_a
                               << " %; stop at " << res.t_stop << " s (theory " << res.t_stop_theory << "), error "
                               << 100 * err_t << " %; at 2 t_stop |v| = " << res.v_end << " m/s, |w| R = " << res.w_end
                               << " m/s; energy ledger error " << res.energy_error);
    // 1 %: the plastic torque is exactly mu_r R F_n; what moves the deceleration is the normal force's
    // oscillation about m g and the shear spring's (both undamped here), and the one-step resolution.
    CHECK(std::fabs(err_a) < 0.01);
    CHECK(std::fabs(err_t) < 0.01);
    CHECK(res.v_end < 1e-3 * v0);  // stopped: the elastic spring and dashpot hold it
    CHECK(res.w_end < 1e-3 * v0);
    CHECK(res.energy_error < 1e-3);  // the plastic work is booked as friction, the dashpot as viscous loss
    const Roll free_roll = roll_on_plane(law, 0, v0);  // no rolling resistance: rolls on (the NoRolling variant)
    CHECK(free_roll.v_end == Approx(v0).epsilon(1e-4));
  }
}

TEST_CASE("rolling resistance between two balls: torque limit mu_r R* F_n on both, opposite; none when rolling stops",
          "[validation][contact][rolling]") {
  // Two held balls of radii 1 and 2 mm pressed together (U_n = 1 um), frictionless (no shear force);
  // B spins at a prescribed rate: the rolling torque saturates at mu_r R* F_n, on B against its spin
  // and the opposite on A. Both laws: R* and F_n are the law's.
  for (ContactLawKind law : {ContactLawKind::linear, ContactLawKind::hertz_mindlin}) {
    const Real ra = 1e-3, rb = 2e-3, u_n = 1e-6, r_eff = ra * rb / (ra + rb), mu_r = 0.2;
    SimParams p = law == ContactLawKind::linear ? exact_params(1e-7) : hertz_params(1e-7);
    p.rolling = {mu_r, 0.3};
    Simulation sim(p);
    auto a = sphere(0, 0, 0, ra, 1e7, 1e7, 0), b = sphere(ra + rb - u_n, 0, 0, rb, 1e7, 1e7, 0);
    a.flags = b.flags = kFixedTranslation | kFixedRotation;
    std::vector<ParticleSpec> v{a, b};
    sim.add_particles(v, false);
    auto& ps = sim.particles();
    ps.wz[1] = 50;  // B rolls about z over A
    sim.run(2000);
    const Real f_n =
        law == ContactLawKind::linear ? 0.5e7 * u_n : 4.0 / 3.0 * e_star() * std::sqrt(r_eff) * std::pow(u_n, 1.5);
    INFO(contact_law_name(law));
    CHECK(ps.fx[1] == Approx(f_n).epsilon(1e-9));
    CHECK(ps.tz[1] == Approx(-mu_r * r_eff * f_n).epsilon(1e-12));
    CHECK(ps.tz[0] == Approx(mu_r * r_eff * f_n).epsilon(1e-12));
    CHECK(ps.tx[1] == 0.0);  // a spin about n (twist) is not rolling
    ps.wz[1] = 0, ps.wx[1] = 30;
    sim.run(10);
    CHECK(ps.tx[1] == 0.0);
    // The spring holds its torque when rolling stops (1e-9: the twist turns it about n by 1.5e-5 rad).
    CHECK(ps.tz[1] == Approx(-mu_r * r_eff * f_n).epsilon(1e-9));
  }
}
