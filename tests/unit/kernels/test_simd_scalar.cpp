// The SIMD and scalar paths of the contact and integration kernels agree lane by lane.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include "dem/kernels/integrate.hpp"
#include "support/scenes.hpp"

using namespace dem;
using namespace dem::test;
namespace k = dem::kernels;

namespace {
// Bitwise: built with -ffp-contract=off (no ISA-dependent FMA contraction) and with the same
// operations in the same order in the scalar code and in every lane, the two paths give the same
// bits (issue 14: results independent of the SIMD width). A mismatch names its first entry.
void check_close(const std::vector<Real>& a, const std::vector<Real>& b, const char* what) {
  REQUIRE(a.size() == b.size());
  std::size_t bad = 0, first = a.size();
  for (std::size_t c = 0; c < a.size(); ++c)
    if (!(a[c] == b[c]) && !(std::isnan(a[c]) && std::isnan(b[c]))) {
      if (bad++ == 0) first = c;
    }
  INFO(what << ": " << bad << " entries differ, the first at " << first);
  CHECK(bad == 0);
}
void check_close_vec(const std::vector<Real>& ax, const std::vector<Real>& ay, const std::vector<Real>& az,
                     const std::vector<Real>& bx, const std::vector<Real>& by, const std::vector<Real>& bz,
                     const char* what) {
  Real field = 0;
  for (std::size_t c = 0; c < ax.size(); ++c)
    field = std::max({field, std::fabs(ax[c]), std::fabs(ay[c]), std::fabs(az[c])});
  CHECK(field > 0);
  check_close(ax, bx, what);
  check_close(ay, by, what);
  check_close(az, bz, what);
}
}  // namespace

namespace {
/// Settles a viscous frictional packing with contact law `Law` (its SimParams from `p`), then runs the
/// pair kernel once on the scalar and once on the SIMD path from the same state.
template <class Law> void check_contact_kernel(SimParams p) {
  INFO("batch width " << k::kBatch << ", law " << Law::model_type::name << (Law::has_rolling ? " + rolling" : ""));
  p.dt = 2e-6;
  p.skin = 5e-4;
  p.gravity = {0, 0, -1000};
  p.has_viscous = true;
  p.beta_n = 0.2;
  p.beta_s = 0.1;
  p.check_timestep = false;
  Simulation sim(p);
  add_random_packing(sim, 600, 0.002, 0.003, 7);
  sim.run(3000);  // settle into contact so history, spins and slip are all non-trivial
  REQUIRE(sim.count_contacts() > 300);

  using F = k::ContactFeatures<true, true, true>;
  PairList a = sim.pairs(), b = sim.pairs();
  const auto& ps = sim.particles();
  const k::BodyView body{ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(), ps.vy.data(),
                         ps.vz.data(), ps.wx.data(), ps.wy.data(), ps.wz.data(), ps.radius.data()};
  const k::BlockRange all{0, a.size()};
  k::compute_contact_forces<Law, F, k::ScalarTag>(all, body, a.view(), p.dt);
  k::compute_contact_forces<Law, F, k::SimdTag>(all, body, b.view(), p.dt);
  check_close(a.f_x, b.f_x, "f_x");
  check_close(a.f_y, b.f_y, "f_y");
  check_close(a.f_z, b.f_z, "f_z");
  check_close_vec(a.ti_x, a.ti_y, a.ti_z, b.ti_x, b.ti_y, b.ti_z, "ti");
  check_close_vec(a.tj_x, a.tj_y, a.tj_z, b.tj_x, b.tj_y, b.tj_z, "tj");
  check_close(a.fs_x, b.fs_x, "fs_x");
  check_close(a.n_y, b.n_y, "n_y");
  check_close(a.overlap, b.overlap, "overlap");
  check_close(a.e_elastic, b.e_elastic, "e_elastic");
  check_close(a.e_slip, b.e_slip, "e_slip");
  check_close(a.e_visc, b.e_visc, "e_visc");
  if constexpr (Law::has_rolling) check_close_vec(a.mr_x, a.mr_y, a.mr_z, b.mr_x, b.mr_y, b.mr_z, "rolling torque");
}
/// Hertz-Mindlin soft enough for the packing's timestep (E = 1 GPa), with Tsuji damping.
SimParams hertz_mindlin(Real restitution = 0.5) {
  SimParams p;
  p.contact_law = ContactLawKind::hertz_mindlin;
  p.hertz_mindlin = {1e9, 0.3, restitution};
  return p;
}
}  // namespace

TEST_CASE("compute_contact_forces: scalar == SIMD lane by lane", "[unit][simd]") {
  check_contact_kernel<k::ContactLaw<k::LinearSpring>>(SimParams{});
}

TEST_CASE("compute_contact_forces with Hertz-Mindlin and rolling resistance: scalar == SIMD lane by lane",
          "[unit][simd][hertz][rolling]") {
  SimParams rolling;
  rolling.rolling = {0.1, 0.3};
  check_contact_kernel<k::ContactLaw<k::LinearSpring, k::RollingResistance>>(rolling);
  check_contact_kernel<k::ContactLaw<k::HertzMindlin>>(hertz_mindlin());
  SimParams hr = hertz_mindlin();
  hr.rolling = {0.1, 0.3};
  check_contact_kernel<k::ContactLaw<k::HertzMindlin, k::RollingResistance>>(hr);
}

TEST_CASE("integrate: scalar == SIMD bitwise", "[unit][simd]") {
  const std::size_t n = 37;  // not a multiple of the batch width: exercises the tail
  std::vector<Real> x(n), y(n), z(n), vx(n), vy(n), vz(n), wx(n), wy(n), wz(n), rx(n), ry(n), rz(n), fx(n), fy(n),
      fz(n), tx(n), ty(n), tz(n), im(n), ii(n), ft(n), fr(n), x0(n, 0), y0(n, 0), z0(n, 0), m(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Real s = static_cast<Real>(i) + 1;
    x[i] = 0.01 * s, y[i] = -0.02 * s, z[i] = 0.003 * s;
    vx[i] = std::sin(s), vy[i] = std::cos(s), vz[i] = (i % 3 == 0) ? 0.0 : -0.5;
    wx[i] = 0.1 * s, wy[i] = -0.2, wz[i] = 0;
    fx[i] = std::cos(2 * s), fy[i] = -1e-3 * s, fz[i] = 0.5, tx[i] = 1e-4, ty[i] = -2e-4 * s, tz[i] = 0;
    m[i] = 1e-5 * s, im[i] = 1 / m[i], ii[i] = 1e8 / s, ft[i] = (i % 5 == 0) ? 0 : 1, fr[i] = (i % 7 == 0) ? 0 : 1;
  }
  auto run = [&](auto path) {
    auto X = x, Y = y, Z = z, VX = vx, VY = vy, VZ = vz, WX = wx, WY = wy, WZ = wz, RX = rx, RY = ry, RZ = rz;
    k::IntegrateView v{X.data(),  Y.data(),  Z.data(),  VX.data(), VY.data(), VZ.data(), WX.data(),
                       WY.data(), WZ.data(), RX.data(), RY.data(), RZ.data(), fx.data(), fy.data(),
                       fz.data(), tx.data(), ty.data(), tz.data(), im.data(), ii.data(), ft.data(),
                       fr.data(), x0.data(), y0.data(), z0.data()};
    v.mass = m.data();
    v.gz = -9.81;
    const auto st = k::integrate<true, true, decltype(path)>(k::BlockRange{0, n}, v, 1e-4, 0.7);
    return std::make_tuple(X, VY, WZ, RX, st.max_disp2);
  };
  const auto s = run(k::ScalarTag{});
  const auto v = run(k::SimdTag{});
  CHECK(std::get<0>(s) == std::get<0>(v));
  CHECK(std::get<1>(s) == std::get<1>(v));
  CHECK(std::get<2>(s) == std::get<2>(v));
  CHECK(std::get<3>(s) == std::get<3>(v));
  CHECK(std::get<4>(s) == std::get<4>(v));
}

TEST_CASE("vsincos: small-angle polynomial within 2 ulp of libm, full range within 4 ulp, scalar == SIMD",
          "[unit][simd]") {
  // |a| <= 0.03 takes the Taylor path (kernels/simd.hpp), beyond it det::sincos (kernels/detmath.hpp,
  // no libm): both exact to double precision as series, so the only error left is the rounding of their
  // operations (and of the range reduction): 2 and 4 ulp bound it (a failure means a wrong coefficient).
  using B = k::RealBatch;
  constexpr std::size_t L = k::kBatch;
  Real worst_s = 0, worst_c = 0, worst_big = 0;
  auto ulp_err = [](Real got, Real want) {
    const Real ulp = std::nextafter(std::fabs(want), 2.0) - std::fabs(want);
    return std::fabs(got - want) / ulp;
  };
  for (int q = -3000; q <= 3000; ++q) {
    const Real a = 0.03 * q / 3000.0 * (1 + 1e-3 * std::sin(q));  // dense, irregular sample of [-0.03, 0.03]
    const Real big = 40.0 * q / 3000.0 + 1e-3 * std::cos(q);      // and of [-40, 40] rad
    Real s = 0, c = 0;
    k::vsincos(a, s, c);
    if (a != 0) worst_s = std::max(worst_s, ulp_err(s, std::sin(a)));
    worst_c = std::max(worst_c, ulp_err(c, std::cos(a)));
    k::vsincos(big, s, c);
    if (std::fabs(std::sin(big)) > 1e-3) worst_big = std::max(worst_big, ulp_err(s, std::sin(big)));
    if (std::fabs(std::cos(big)) > 1e-3) worst_big = std::max(worst_big, ulp_err(c, std::cos(big)));
    alignas(64) Real in[L], so[L], co[L];
    for (std::size_t l = 0; l < L; ++l) in[l] = (l % 2 ? big : a) * (1 - 0.1 * static_cast<Real>(l));  // mixed lanes
    B bs, bc;
    k::vsincos(k::load<B>(in), bs, bc);
    k::store<B>(so, bs), k::store<B>(co, bc);
    for (std::size_t l = 0; l < L; ++l) {
      Real s1 = 0, c1 = 0;
      k::vsincos(in[l], s1, c1);
      REQUIRE(so[l] == s1);  // same polynomial, same operations in both paths
      REQUIRE(co[l] == c1);
    }
  }
  INFO("worst sin error " << worst_s << " ulp, worst cos error " << worst_c << " ulp, full range " << worst_big);
  CHECK(worst_s <= 2);
  CHECK(worst_c <= 2);
  CHECK(worst_big <= 4);
}
