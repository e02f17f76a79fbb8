// Every reduction of the trajectory gives the same bits for every SIMD width (issue 14): the virtual
// lane sums (kernels::LaneSums) against the scalar order written out, and the integrator's energy sums
// and the membrane's row reductions for T = Real (the scalar build's path) and every xsimd batch width
// this build can run (SSE2 x2, AVX x4, AVX2 x4, AVX-512 x8, NEON x2), bit for bit. Together with
// test_cross_isa (whole runs of three builds) this is the proof that results do not depend on the ISA.
#include <catch2/catch.hpp>
#include <cmath>
#include <tuple>
#include <vector>
#include "dem/kernels/integrate.hpp"
#include "dem/membrane/row_reductions.hpp"

using namespace dem;
namespace k = dem::kernels;

namespace {
#if defined(DEM_SIMD_SCALAR)
using Widths = std::tuple<Real>;
#else
using Widths = std::tuple<Real
#if XSIMD_WITH_SSE2
                          ,
                          xsimd::batch<Real, xsimd::sse2>
#endif
#if XSIMD_WITH_AVX
                          ,
                          xsimd::batch<Real, xsimd::avx>
#endif
#if XSIMD_WITH_AVX2
                          ,
                          xsimd::batch<Real, xsimd::avx2>
#endif
#if XSIMD_WITH_AVX512F
                          ,
                          xsimd::batch<Real, xsimd::avx512f>
#endif
#if XSIMD_WITH_NEON64
                          ,
                          xsimd::batch<Real, xsimd::neon64>
#endif
                          >;
#endif

/// Values of very different magnitudes and signs, so that any change of summation order changes bits.
std::vector<Real> awkward(std::size_t n, Real seed) {
  std::vector<Real> v(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Real s = static_cast<Real>(i) + seed;
    v[i] = std::sin(1.7 * s) * std::pow(10.0, static_cast<Real>(static_cast<int>(i * 7 % 13) - 6));
  }
  return v;
}

/// The documented order, written out with scalars: element i of [0, n - n % 8) in lane i % 8, the
/// lanes combined as ((0+4)+(2+6))+((1+5)+(3+7)), then the tail added in index order.
Real reference_sum(const std::vector<Real>& v) {
  Real lane[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  std::size_t i = 0;
  for (; i + 8 <= v.size(); i += 8)
    for (std::size_t l = 0; l < 8; ++l) lane[l] += v[i + l];
  Real s = ((lane[0] + lane[4]) + (lane[2] + lane[6])) + ((lane[1] + lane[5]) + (lane[3] + lane[7]));
  Real tail = 0;
  for (; i < v.size(); ++i) tail += v[i];
  return s + tail;
}

template <class T> Real lane_sum(const std::vector<Real>& v) {
  k::LaneSums<T> acc;
  constexpr std::size_t W = k::lanes_of<T>;
  std::size_t i = 0;
  for (; i + k::kLanes <= v.size(); i += k::kLanes)
    for (std::size_t q = 0; q < k::LaneSums<T>::kParts; ++q) acc.part[q] += k::load<T>(v.data() + i + q * W);
  Real tail = 0;
  for (; i < v.size(); ++i) tail += v[i];
  return acc.sum() + tail;
}
}  // namespace

TEMPLATE_LIST_TEST_CASE("LaneSums: the fixed 8-lane order for every width", "[unit][simd][lanes]", Widths) {
  INFO("width " << k::lanes_of<TestType>);
  for (std::size_t n : {0u, 1u, 7u, 8u, 9u, 63u, 64u, 121u, 1000u, 1027u}) {
    const auto v = awkward(n, 0.3);
    const Real ref = reference_sum(v);
    const Real got = lane_sum<TestType>(v);
    INFO("n = " << n);
    CHECK(got == ref);  // bitwise: the same additions in the same order
  }
  // The order really is not the serial one (so the test above could tell them apart).
  const auto v = awkward(1000, 0.3);
  Real serial = 0;
  for (Real x : v) serial += x;
  CHECK(serial != reference_sum(v));
}

TEMPLATE_LIST_TEST_CASE("integrate: state and energy sums bitwise equal for every width", "[unit][simd][lanes]",
                        Widths) {
  INFO("width " << k::lanes_of<TestType>);
  const std::size_t n = 1027;  // 128 lane blocks and a tail of 3
  std::vector<Real> x(n), y(n), z(n), vx(n), vy(n), vz(n), wx(n), wy(n), wz(n), rx(n), ry(n), rz(n), fx(n), fy(n),
      fz(n), tx(n), ty(n), tz(n), im(n), ii(n), ft(n), fr(n), x0(n, 0), y0(n, 0), z0(n, 0), m(n), ax(n), bx(n);
  for (std::size_t i = 0; i < n; ++i) {
    const Real s = static_cast<Real>(i) + 1;
    x[i] = 0.01 * s, y[i] = -0.02 * s, z[i] = 0.003 * s;
    vx[i] = std::sin(s), vy[i] = std::cos(s) * 1e-3, vz[i] = (i % 3 == 0) ? 0.0 : -0.5;
    wx[i] = 0.1 * s, wy[i] = -0.2, wz[i] = std::sin(3 * s);
    fx[i] = std::cos(2 * s), fy[i] = -1e-3 * s, fz[i] = 0.5 * std::sin(s * s), tx[i] = 1e-4, ty[i] = -2e-4 * s,
    tz[i] = 0;
    m[i] = 1e-5 * s, im[i] = 1 / m[i], ii[i] = 1e8 / s, ft[i] = (i % 5 == 0) ? 0 : 1, fr[i] = (i % 7 == 0) ? 0 : 1;
    ax[i] = 1e-3 * std::cos(5 * s), bx[i] = 0.5 * ax[i];
  }
  auto run = [&](auto tag) {
    using T = decltype(tag);
    auto X = x, VY = vy, WZ = wz, RX = rx, Y = y, Z = z, VX = vx, VZ = vz, WX = wx, WY = wy, RY = ry, RZ = rz;
    k::IntegrateView v{X.data(),  Y.data(),  Z.data(),  VX.data(), VY.data(), VZ.data(), WX.data(),
                       WY.data(), WZ.data(), RX.data(), RY.data(), RZ.data(), fx.data(), fy.data(),
                       fz.data(), tx.data(), ty.data(), tz.data(), im.data(), ii.data(), ft.data(),
                       fr.data(), x0.data(), y0.data(), z0.data()};
    v.mass = m.data();
    v.ax = ax.data(), v.ix = bx.data();
    v.gz = -9.81;
    // Two fixed blocks, as reduce_blocks hands them out (a block starts at a multiple of the grain).
    k::IntegrateStats st = k::integrate<true, true, k::SimdTag, T>(k::BlockRange{0, 512}, v, 1e-4, 0.7);
    const k::IntegrateStats st2 = k::integrate<true, true, k::SimdTag, T>(k::BlockRange{512, n}, v, 1e-4, 0.7);
    st.kinetic += st2.kinetic, st.work_damping += st2.work_damping, st.work_body += st2.work_body;
    st.work_internal += st2.work_internal, st.max_disp2 = std::max(st.max_disp2, st2.max_disp2);
    return std::make_tuple(X, VY, WZ, RX, st.max_disp2, st.kinetic, st.work_damping, st.work_body, st.work_internal);
  };
  const auto ref = run(Real{});
  const auto got = run(TestType{});
  CHECK(std::get<0>(got) == std::get<0>(ref));
  CHECK(std::get<1>(got) == std::get<1>(ref));
  CHECK(std::get<2>(got) == std::get<2>(ref));
  CHECK(std::get<3>(got) == std::get<3>(ref));
  CHECK(std::get<4>(got) == std::get<4>(ref));
  CHECK(std::get<5>(got) == std::get<5>(ref));  // kinetic energy
  CHECK(std::get<6>(got) == std::get<6>(ref));  // damping work
  CHECK(std::get<7>(got) == std::get<7>(ref));  // body work
  CHECK(std::get<8>(got) == std::get<8>(ref));  // internal work
  CHECK(std::get<5>(ref) > 0);
}

TEMPLATE_LIST_TEST_CASE("reduce_row: every field bitwise equal for every width", "[unit][simd][lanes]", Widths) {
  INFO("width " << k::lanes_of<TestType>);
  for (std::size_t n : {5u, 9u, 10u, 17u, 66u, 121u, 127u}) {
    std::vector<Real> x(n), y(n), z(n), r(n);
    for (std::size_t j = 0; j < n; ++j) {
      const Real th = 2 * 3.141592653589793 * static_cast<Real>(j) / static_cast<Real>(n);
      const Real rad = 0.025 * (1 + 0.01 * std::sin(7.0 * th) + (j == n / 3 ? -0.2 : 0.0));  // one dent: not convex
      x[j] = rad * std::cos(th), y[j] = rad * std::sin(th), z[j] = 0.05 + 1e-4 * std::cos(3.0 * th);
      r[j] = 6.7e-4 * (1 + 1e-3 * std::sin(11.0 * th));
    }
    const membrane::RowGeom a = membrane::reduce_row<Real>(x.data(), y.data(), z.data(), r.data(), n);
    const membrane::RowGeom b = membrane::reduce_row<TestType>(x.data(), y.data(), z.data(), r.data(), n);
    INFO("n = " << n);
    CHECK(a.z_mean == b.z_mean);
    CHECK(a.perimeter == b.perimeter);
    CHECK(a.area == b.area);
    CHECK(a.r_mean == b.r_mean);
    CHECK(a.cx == b.cx);
    CHECK(a.cy == b.cy);
    CHECK(a.radial_scatter == b.radial_scatter);
    CHECK(a.radial_min == b.radial_min);
    CHECK(a.max_gap == b.max_gap);
    CHECK(a.mean_gap == b.mean_gap);
    CHECK(a.max_gap_col == b.max_gap_col);
    CHECK(a.is_convex == b.is_convex);
    CHECK(a.is_self_intersecting == b.is_self_intersecting);
    // and the perimeter is the documented order of the segment lengths (lane blocks over j + 2 < n)
    std::vector<Real> seg;
    for (std::size_t j = 0; j < n; ++j) {
      const std::size_t kq = j + 1 == n ? 0 : j + 1;
      seg.push_back(std::sqrt((x[kq] - x[j]) * (x[kq] - x[j]) + (y[kq] - y[j]) * (y[kq] - y[j])));
    }
    Real lane[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    std::size_t j = 0;
    for (; j + 9 < n; j += 8)
      for (std::size_t l = 0; l < 8; ++l) lane[l] += seg[j + l];
    Real tail = 0;
    for (; j < n; ++j) tail += seg[j];
    CHECK(a.perimeter ==
          ((lane[0] + lane[4]) + (lane[2] + lane[6])) + ((lane[1] + lane[5]) + (lane[3] + lane[7])) + tail);
  }
}
