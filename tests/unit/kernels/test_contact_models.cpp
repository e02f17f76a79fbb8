// Unit tests of the contact laws (kernels/contact_models.hpp): the building blocks (series rule, shear
// rotation, Coulomb limit) and the models (linear, Hertz-Mindlin, rolling resistance).
#include <catch2/catch.hpp>
#include <cmath>
#include <cstring>
#include <type_traits>
#include <vector>
#include "dem/kernels/contact_models.hpp"

using namespace dem;
using namespace dem::kernels;

TEST_CASE("series_stiffness: PFC series rule", "[unit][contact]") {
  CHECK(series_stiffness(1e7, 1e7) == Approx(5e6).epsilon(1e-15));
  CHECK(series_stiffness(1e7, 3e7) == Approx(7.5e6).epsilon(1e-15));
  CHECK(series_stiffness(0, 0) == 0);
  CHECK(series_stiffness(2e6, 3e6) == series_stiffness(3e6, 2e6));  // symmetric i <-> j
}

TEST_CASE("rotate_shear: exact rotation into the new contact plane keeps magnitude", "[unit][contact]") {
  const Real a = 0.3;  // rotate n about z by 0.3 rad
  Vec3<Real> n_old{1, 0, 0}, n{std::cos(a), std::sin(a), 0};
  Vec3<Real> fs{0, 2.0, 1.0};  // perpendicular to n_old
  rotate_shear(fs, n_old, n, Real(0));
  // Rodrigues about z by a: (0, 2, 1) -> (-2 sin a, 2 cos a, 1). Tolerance: a few ulp of the operands.
  CHECK(fs.x == Approx(-2 * std::sin(a)).epsilon(1e-14));
  CHECK(fs.y == Approx(2 * std::cos(a)).epsilon(1e-14));
  CHECK(fs.z == Approx(1.0).epsilon(1e-14));
  CHECK(std::fabs(dot(fs, n)) < 1e-15);
}

TEST_CASE("rotate_shear: twist about n by phi", "[unit][contact]") {
  Vec3<Real> n{0, 0, 1};
  Vec3<Real> fs{1.0, 0, 0};
  rotate_shear(fs, n, n, Real(0.5));
  CHECK(fs.x == Approx(std::cos(0.5)).epsilon(1e-15));
  CHECK(fs.y == Approx(std::sin(0.5)).epsilon(1e-15));
  CHECK(std::fabs(fs.z) < 1e-16);
}

TEST_CASE("rotate_shear: new contact (n_old = 0) leaves zero history zero", "[unit][contact]") {
  Vec3<Real> fs{0, 0, 0};
  rotate_shear(fs, Vec3<Real>{0, 0, 0}, Vec3<Real>{0, 1, 0}, Real(0.1));
  CHECK(fs.x == 0);
  CHECK(fs.y == 0);
  CHECK(fs.z == 0);
}

TEST_CASE("coulomb_limit: slip plateau is exactly mu Fn, dissipation = force x slip", "[unit][contact]") {
  Vec3<Real> fs{3.0, 4.0, 0};  // |fs| = 5
  const Real ks = 2.0;
  const Real e = coulomb_limit(fs, Real(2.5), ks);
  CHECK(std::sqrt(dot(fs, fs)) == Approx(2.5).epsilon(1e-15));
  CHECK(fs.x / fs.y == Approx(0.75).epsilon(1e-15));          // direction kept
  CHECK(e == Approx(2.5 * (5.0 - 2.5) / ks).epsilon(1e-15));  // friction force x slip
  Vec3<Real> stick{0.1, 0, 0};
  CHECK(coulomb_limit(stick, Real(1.0), ks) == 0);
  CHECK(stick.x == 0.1);
}

// --- the contact laws (kernels::ContactLaw): the four standard tests of each model -----------------
// (a) analytic values at two overlaps, (b) F = dU/d(delta) by central difference, (c) scalar == every
// batch lane (bitwise: -ffp-contract=off and the same operations in every lane, docs/determinism.md),
// (d) zero force at zero overlap and constants symmetric in A and B.

using Catch::Matchers::WithinAbs;
using Catch::Matchers::WithinRel;

static_assert(ContactModel<LinearSpring> && ContactModel<HertzMindlin>);
static_assert(RollingModel<NoRolling> && RollingModel<RollingResistance>);
static_assert(ContactLaw<LinearSpring>::n_constants == 5 && !ContactLaw<LinearSpring>::has_rolling);
static_assert(ContactLaw<HertzMindlin, RollingResistance>::n_constants == 8);

namespace {
constexpr Real kPi = 3.14159265358979323846;
ContactBody ball_body(Real r, Real rho = 2650, Real mu = 0.5) {
  const Real m = rho * 4.0 / 3.0 * kPi * r * r * r, inertia = 0.4 * m * r * r;
  return ContactBody{1e7, 2e7, mu, 1 / r, 1 / m, 1 / inertia};
}
Real mass_of(const ContactBody& b) { return 1 / b.inv_mass; }
ContactPair pair_of(const ContactBody& a, const ContactBody& b) {
  return ContactPair{a, b, 1 / (a.inv_mass + b.inv_mass)};
}
HertzMindlin::Params glass() { return HertzMindlin::Params{70e9, 0.3, 0.5}; }
template <class M> typename M::Params params_of() {
  if constexpr (std::is_same_v<M, HertzMindlin>) return glass();
  else return LinearSpring::Params{0.2, 0.1};
}
/// U(delta) of the normal spring alone (no shear force).
template <class M> Real normal_energy(const typename M::template Constants<Real>& k, Real u) {
  return M::elastic_energy(k, M::springs(k, u), u, Vec3<Real>{0, 0, 0});
}
}  // namespace

TEST_CASE("hertz_mindlin: normal force grows as delta^1.5, k_t = 8 G* sqrt(R* delta)", "[unit][contact]") {
  const ContactBody a = ball_body(1e-3), b = ball_body(2e-3);
  const auto prm = glass();
  const auto k = HertzMindlin::pair_constants(prm, pair_of(a, b), false);
  const Real r_eff = 2e-3 / 3, e_star = 70e9 / (2 * (1 - 0.09)), g_star = 70e9 / (4 * 1.7 * 1.3);
  for (Real delta : {1e-6, 4e-6}) {
    const auto s = HertzMindlin::springs(k, delta);
    // 1e-14: a handful of roundings on each side (std::pow in the test, square roots in the model).
    CHECK_THAT(s.f_n, WithinRel(4.0 / 3.0 * e_star * std::sqrt(r_eff) * std::pow(delta, 1.5), 1e-14));
    CHECK_THAT(s.k_t, WithinRel(8 * g_star * std::sqrt(r_eff * delta), 1e-14));
    const Stiffness st = HertzMindlin::stiffness(k, delta);
    CHECK_THAT(st.k_n, WithinRel(2 * e_star * std::sqrt(r_eff * delta), 1e-14));
    CHECK(st.k_t == s.k_t);
  }
  CHECK_THAT(HertzMindlin::springs(k, 4e-6).f_n / HertzMindlin::springs(k, 1e-6).f_n, WithinRel(8.0, 1e-14));
}

TEST_CASE("linear: F_n = K_n delta with the series rule, K_s constant", "[unit][contact]") {
  const ContactBody a = ball_body(1e-3), b = ball_body(2e-3);
  auto b2 = b;
  b2.k_n = 3e7, b2.k_s = 1e7;
  const auto k = LinearSpring::pair_constants(LinearSpring::Params{}, pair_of(a, b2), false);
  for (Real delta : {1e-6, 4e-6}) {
    const auto s = LinearSpring::springs(k, delta);
    CHECK_THAT(s.f_n, WithinRel(7.5e6 * delta, 1e-15));
    CHECK_THAT(s.k_t, WithinRel(2e7 * 1e7 / 3e7, 1e-15));
  }
  CHECK(k.c_n == 0);  // no dashpots unless viscous
}

TEMPLATE_TEST_CASE("contact models: F_n = dU/d(delta) and k_n = dF_n/d(delta) by central difference", "[unit][contact]",
                   LinearSpring, HertzMindlin) {
  using M = TestType;
  const auto k = M::pair_constants(params_of<M>(), pair_of(ball_body(1e-3), ball_body(1.5e-3)), false);
  for (Real delta : {2e-7, 3e-6}) {
    const Real h = 1e-4 * delta;
    const Real f_num = (normal_energy<M>(k, delta + h) - normal_energy<M>(k, delta - h)) / (2 * h);
    const Real k_num = (M::springs(k, delta + h).f_n - M::springs(k, delta - h).f_n) / (2 * h);
    // 1e-7: the central difference's O(h^2) error (h / delta = 1e-4) plus round-off of U / h.
    CHECK_THAT(f_num, WithinRel(M::springs(k, delta).f_n, 1e-7));
    CHECK_THAT(k_num, WithinRel(M::stiffness(k, delta).k_n, 1e-7));
  }
}

TEMPLATE_TEST_CASE("contact models: zero force at zero overlap, constants symmetric in A and B", "[unit][contact]",
                   LinearSpring, HertzMindlin) {
  using M = TestType;
  const ContactBody a = ball_body(1e-3, 2650, 0.4), b = ball_body(1.7e-3, 7800, 0.6);
  const auto kab = M::pair_constants(params_of<M>(), pair_of(a, b), true);
  const auto kba = M::pair_constants(params_of<M>(), pair_of(b, a), true);
  std::vector<Real> vab, vba;
  M::template Constants<Real>::members(kab, [&](const Real& v) { vab.push_back(v); });
  M::template Constants<Real>::members(kba, [&](const Real& v) { vba.push_back(v); });
  CHECK(vab == vba);  // bitwise
  CHECK(kab.mu == 0.4);
  CHECK(M::springs(kab, 0.0).f_n == 0);
  CHECK(normal_energy<M>(kab, 0.0) == 0);
  // At zero overlap the Coulomb limit is 0: the shear force goes, the contact carries nothing.
  Vec3<Real> fs{1e-3, 0, 0};
  const auto cf = contact_force<M, false>(kab, Real(0), Real(0), Vec3<Real>{0.01, 0, 0}, fs, 1e-6, false);
  CHECK(cf.f_n == 0);
  CHECK(dot(fs, fs) == 0);
}

TEST_CASE("hertz_mindlin: damping ratio beta = ln e / sqrt(ln^2 e + pi^2), none at e = 1", "[unit][contact]") {
  for (Real e : {0.1, 0.5, 0.9}) {
    const Real l = std::log(e);
    // 4e-16: det::log is within 2 ulp of libm, the rest is exact arithmetic rounded twice.
    CHECK_THAT(HertzMindlin::damping_ratio(e), WithinRel(l / std::sqrt(l * l + kPi * kPi), 4e-16));
  }
  CHECK(HertzMindlin::damping_ratio(1.0) == 0);
  CHECK(HertzMindlin::damping_ratio(0.5) == Approx(-0.2155).epsilon(1e-3));
  // gamma_n = -2 sqrt(5/6) beta sqrt(S_n m*), S_n = 2 E* sqrt(R* delta) (Tsuji; LIGGGHTS' hertz).
  const ContactPair q = pair_of(ball_body(1e-3), ball_body(1e-3));
  const auto k = HertzMindlin::pair_constants(glass(), q, true);
  const Real delta = 2e-6, e_star = 70e9 / (2 * 0.91), beta = HertzMindlin::damping_ratio(0.5);
  const Real s_n = 2 * e_star * std::sqrt(0.5e-3 * delta);
  CHECK_THAT(HertzMindlin::dashpots(k, delta).c_n,
             WithinRel(-2 * std::sqrt(5.0 / 6.0) * beta * std::sqrt(s_n * q.m_eff), 1e-14));
}

TEST_CASE("rolling resistance (Ai et al. type C): elastic -k_r theta, plastic limit mu_r R* F_n, dashpot below it",
          "[unit][contact]") {
  const ContactBody a = ball_body(1e-3), b = ball_body(2e-3);
  const RollingResistance::Params prm{0.1, 0.3};
  const auto k = RollingResistance::pair_constants(prm, pair_of(a, b));
  const Real r_eff = 2e-3 / 3, k_t = 4e6, k_r = k_t * r_eff * r_eff, f_n = 2.0, dt = 1e-6;
  CHECK_THAT(k.r_eff2, WithinRel(r_eff * r_eff, 1e-15));
  CHECK_THAT(k.m_max, WithinRel(0.1 * r_eff, 1e-15));
  const Real i_a = 1 / a.inv_inertia + mass_of(a) * 1e-6, i_b = 1 / b.inv_inertia + mass_of(b) * 4e-6;
  const Real i_r = 1 / (1 / i_a + 1 / i_b);  // Ai et al. (2011) eq. for the rolling inertia
  CHECK_THAT(k.c_r, WithinRel(2 * 0.3 * std::sqrt(i_r), 1e-14));
  // Elastic: 10 steps of a small rolling spin build M = -k_r theta, plus the dashpot -C_r w.
  const Vec3<Real> w{0, 2.0, 0};
  Vec3<Real> m{0, 0, 0};
  RollingResistance::Torque<Real> t{};
  for (int s = 0; s < 10; ++s) t = RollingResistance::torque(k, k_t, f_n, w, m, dt);
  CHECK_THAT(m.y, WithinRel(-k_r * 2.0 * 10 * dt, 1e-13));
  CHECK_THAT(t.m.y, WithinRel(m.y - 0.6 * std::sqrt(i_r * k_r) * 2.0, 1e-13));
  CHECK_THAT(t.e_elastic, WithinRel(0.5 * m.y * m.y / k_r, 1e-13));
  CHECK(t.e_slip == 0);
  // Plastic: far beyond the limit |M| = mu_r R* F_n exactly, no dashpot, work M_m (|M_trial| - M_m) / k_r.
  const Vec3<Real> w_fast{0, 0, -3e4};
  t = RollingResistance::torque(k, k_t, f_n, w_fast, m, dt);
  const Real m_trial = std::fabs(m.y);
  CHECK_THAT(std::sqrt(dot(m, m)), WithinRel(0.1 * r_eff * f_n, 1e-15));
  CHECK(t.m.z == m.z);  // no dashpot once fully mobilised
  CHECK(t.e_slip > 0);
  CHECK(m_trial > 0);
}

TEMPLATE_TEST_CASE("contact models: scalar == every batch lane (force update, energy, rolling torque)",
                   "[unit][contact][simd]", LinearSpring, HertzMindlin) {
  using M = TestType;
  using B = RealBatch;
  constexpr std::size_t L = kBatch;
  INFO("batch width " << L);
  const auto prm = params_of<M>();
  using K = typename M::template Constants<Real>;
  using KB = typename M::template Constants<B>;
  const RollingResistance::Params rprm{0.05, 0.3};
  for (int trial = 0; trial < 50; ++trial) {
    alignas(64) Real u[L], vn[L], vs[3][L], fs[3][L], w[3][L], mr[3][L];
    K ks[L];
    RollingResistance::Constants<Real> rk[L];
    for (std::size_t l = 0; l < L; ++l) {
      const Real q = static_cast<Real>(trial * 7 + static_cast<int>(l));
      const ContactPair pr =
          pair_of(ball_body(1e-3 * (1 + 0.1 * std::sin(q))), ball_body(1.5e-3 * (1 + 0.1 * std::cos(q))));
      ks[l] = M::pair_constants(prm, pr, true);
      rk[l] = RollingResistance::pair_constants(rprm, pr);
      u[l] = 1e-6 * std::sin(0.7 * q) + (l == 0 ? 0.0 : 2e-7);  // some lanes apart (U_n < 0), one at 0 on trial 0
      if (trial == 0 && l == 0) u[l] = 0;
      vn[l] = 0.01 * std::cos(q);
      for (int d = 0; d < 3; ++d) {
        vs[d][l] = 0.02 * std::sin(q + d), fs[d][l] = 0.05 * std::cos(2 * q + d) * (trial % 3);
        w[d][l] = 5 * std::sin(3 * q + d), mr[d][l] = 1e-5 * std::cos(q - d) * (trial % 2);
      }
    }
    // Batch: one contact per lane.
    KB kb;
    {
      std::size_t col = 0;
      KB::members(kb, [&](B& v) {
        alignas(64) Real lane[L];
        for (std::size_t l = 0; l < L; ++l) {
          std::size_t c = 0;
          K::members(ks[l], [&](const Real& x) {
            if (c++ == col) lane[l] = x;
          });
        }
        v = load<B>(lane);
        ++col;
      });
    }
    RollingResistance::Constants<B> rkb;
    {
      alignas(64) Real a0[L], a1[L], a2[L];
      for (std::size_t l = 0; l < L; ++l) a0[l] = rk[l].r_eff2, a1[l] = rk[l].m_max, a2[l] = rk[l].c_r;
      rkb = {load<B>(a0), load<B>(a1), load<B>(a2)};
    }
    Vec3<B> fsb{load<B>(fs[0]), load<B>(fs[1]), load<B>(fs[2])}, mrb{load<B>(mr[0]), load<B>(mr[1]), load<B>(mr[2])};
    const Vec3<B> vsb{load<B>(vs[0]), load<B>(vs[1]), load<B>(vs[2])}, wb{load<B>(w[0]), load<B>(w[1]), load<B>(w[2])};
    const bool no_tension = trial % 2 == 1;
    const auto cb = contact_force<M, true>(kb, load<B>(u), load<B>(vn), vsb, fsb, 1e-6, no_tension);
    const B eb = M::elastic_energy(kb, cb.spring, load<B>(u), fsb);
    const auto tb = RollingResistance::torque(rkb, cb.spring.k_t, cb.spring.f_n, wb, mrb, 1e-6);
    alignas(64) Real out[12][L];
    store<B>(out[0], cb.f_n), store<B>(out[1], fsb.x), store<B>(out[2], fsb.z), store<B>(out[3], cb.f_visc.y);
    store<B>(out[4], cb.e_slip), store<B>(out[5], cb.e_visc), store<B>(out[6], eb), store<B>(out[7], tb.m.x);
    store<B>(out[8], tb.e_elastic), store<B>(out[9], tb.e_slip), store<B>(out[10], tb.e_visc), store<B>(out[11], mrb.y);
    for (std::size_t l = 0; l < L; ++l) {
      Vec3<Real> f1{fs[0][l], fs[1][l], fs[2][l]}, m1{mr[0][l], mr[1][l], mr[2][l]};
      const auto c1 =
          contact_force<M, true>(ks[l], u[l], vn[l], Vec3<Real>{vs[0][l], vs[1][l], vs[2][l]}, f1, 1e-6, no_tension);
      const Real e1 = M::elastic_energy(ks[l], c1.spring, u[l], f1);
      const auto t1 = RollingResistance::torque(rk[l], c1.spring.k_t, c1.spring.f_n,
                                                Vec3<Real>{w[0][l], w[1][l], w[2][l]}, m1, 1e-6);
      const Real want[12] = {c1.f_n, f1.x,   f1.z,         c1.f_visc.y, c1.e_slip, c1.e_visc,
                             e1,     t1.m.x, t1.e_elastic, t1.e_slip,   t1.e_visc, m1.y};
      for (int q = 0; q < 12; ++q) {
        INFO("trial " << trial << " lane " << l << " output " << q << ": " << out[q][l] << " vs " << want[q]);
        REQUIRE(std::memcmp(&out[q][l], &want[q], sizeof(Real)) == 0);
      }
    }
  }
}
