// Bond kernels called directly on views: balance of linear and angular momentum, zero force in the
// installation state, and the breakage-mode classification.
#include <catch2/catch.hpp>
#include <cstring>
#include <array>
#include <cmath>
#include <vector>
#include "dem/kernels/bond_forces.hpp"

using namespace dem;
using namespace dem::kernels;

namespace {
// One bond between two bodies with arbitrary (non-symmetric) state; owns all arrays.
struct OneBond {
  std::array<Real, 2> x{0.1, 0.1032}, y{-0.2, -0.1995}, z{0.05, 0.0503}, vx{0.01, -0.02}, vy{0.03, 0.005},
      vz{-0.01, 0.02}, wx{1.0, -2.0}, wy{0.5, 3.0}, wz{-1.5, 0.7}, r{1.5e-3, 1.7e-3};
  Index i = 0, j = 1;
  BondKind kind;
  std::uint8_t intact = 1;
  Real k_n = 3e12, k_s = 2e12, mu = 0.5, r_bar = 1e-3, s_n = 1e100, s_s = 1e100;
  Real fn = 2.0, fs[3] = {0, 0, 0}, mn = 1e-3, ms[3] = {0, 0, 0}, n[3] = {0, 0, 0};
  Real f[3], ti[3], tj[3], overlap, e_el, e_slip;
  BreakMode mode = BreakMode::none;
  explicit OneBond(BondKind k) : kind(k) {
    if (k == BondKind::contact) k_n = 5e6, k_s = 4e6;
  }
  BodyView body() const {
    return {x.data(), y.data(), z.data(), vx.data(), vy.data(), vz.data(), wx.data(), wy.data(), wz.data(), r.data()};
  }
  BondView view() {
    return {1,     &i,     &j,     &kind,  &intact, &k_n,   &k_s,   &mu,      &r_bar, &s_n,    &s_s, &fn,
            fs,    fs + 1, fs + 2, &mn,    ms,      ms + 1, ms + 2, n,        n + 1,  n + 2,   f,    f + 1,
            f + 2, ti,     ti + 1, ti + 2, tj,      tj + 1, tj + 2, &overlap, &e_el,  &e_slip, &mode};
  }
};
}  // namespace

TEST_CASE("bond kernel: forces and moments balance linear and angular momentum", "[unit][bonds]") {
  for (BondKind kind : {BondKind::contact, BondKind::parallel}) {
    OneBond b(kind);
    const BondView v = b.view();
    for (int s = 0; s < 3; ++s) compute_bond_forces<true>(BlockRange{0, 1}, b.body(), v, 1e-6);
    // Force on j is +F, on i -F (by construction). Angular momentum about the origin:
    // x_i x (-F) + t_i + x_j x F + t_j = 0 (lever arms at the contact point, couple M on j, -M on i).
    const Real F[3] = {b.f[0], b.f[1], b.f[2]};
    auto cross = [](const Real* a, const Real* c, Real* o) {
      o[0] = a[1] * c[2] - a[2] * c[1], o[1] = a[2] * c[0] - a[0] * c[2], o[2] = a[0] * c[1] - a[1] * c[0];
    };
    const Real xi[3] = {b.x[0], b.y[0], b.z[0]}, xj[3] = {b.x[1], b.y[1], b.z[1]};
    Real ci[3], cj[3];
    cross(xi, F, ci);
    cross(xj, F, cj);
    const Real fmag = std::sqrt(F[0] * F[0] + F[1] * F[1] + F[2] * F[2]);
    REQUIRE(fmag > 0);
    for (int a = 0; a < 3; ++a) {
      const Real l_total = -ci[a] + b.ti[a] + cj[a] + b.tj[a];
      // Round-off scale: |x| |F| ~ 0.2 m * |F|, 1e-12 relative.
      CHECK(std::fabs(l_total) < 1e-12 * 0.3 * fmag + 1e-18);
    }
    CHECK(b.e_el > 0);
  }
}

TEST_CASE("bond kernel: a fresh parallel bond at rest carries nothing; classification of modes", "[unit][bonds]") {
  OneBond b(BondKind::parallel);
  b.fn = b.mn = 0;
  b.vx = b.vy = b.vz = b.wx = b.wy = b.wz = {0, 0};
  const BondView v = b.view();
  compute_bond_forces<true>(BlockRange{0, 1}, b.body(), v, 1e-6);
  CHECK(b.f[0] == 0.0);
  CHECK(b.tj[2] == 0.0);
  CHECK(b.e_el == 0.0);
  const BondSection sec = bond_section(b.r_bar);
  b.s_n = b.s_s = 10e6;
  // Tension dominant: F̄_n = -0.8 σ_c A and a small bending moment.
  b.fn = -0.8 * b.s_n * sec.area, b.ms[0] = 0.3 * b.s_n * sec.inertia / b.r_bar, b.ms[1] = b.ms[2] = 0, b.mn = 0;
  check_bond_breakage(BlockRange{0, 1}, v);
  CHECK(b.mode == BreakMode::tension);
  b.fn = -0.3 * b.s_n * sec.area, b.ms[0] = 0.8 * b.s_n * sec.inertia / b.r_bar;
  check_bond_breakage(BlockRange{0, 1}, v);
  CHECK(b.mode == BreakMode::bending);
  b.fn = 0, b.ms[0] = 0, b.mn = 1.01 * b.s_s * sec.polar / b.r_bar;
  check_bond_breakage(BlockRange{0, 1}, v);
  CHECK(b.mode == BreakMode::twisting);
  b.mn = 0.99 * b.s_s * sec.polar / b.r_bar;
  check_bond_breakage(BlockRange{0, 1}, v);
  CHECK(b.mode == BreakMode::none);  // below both criteria
  b.fs[1] = 0.5 * b.s_s * sec.area;  // shear + twist: 0.5 + 0.99 > 1, shear term smaller
  check_bond_breakage(BlockRange{0, 1}, v);
  CHECK(b.mode == BreakMode::twisting);
  b.mn = 0.2 * b.s_s * sec.polar / b.r_bar;  // 0.5 + 0.2 < 1
  check_bond_breakage(BlockRange{0, 1}, v);
  CHECK(b.mode == BreakMode::none);
  b.fs[1] = 0.9 * b.s_s * sec.area;
  check_bond_breakage(BlockRange{0, 1}, v);
  CHECK(b.mode == BreakMode::shear);
  b.intact = 0;
  check_bond_breakage(BlockRange{0, 1}, v);
  CHECK(b.mode == BreakMode::none);  // broken bonds are never re-broken
}

TEST_CASE("bond kernel: the SIMD path of parallel bonds, intact or broken, equals the scalar path",
          "[unit][bonds][simd]") {
  // 3 batches of parallel bonds between random bodies, stepped 5 times from a stressed state; both
  // paths do the same operations lane by lane and nothing is contracted into FMAs (-ffp-contract=off),
  // so they agree bit for bit (issue 14), signed zeros included. Broken: none; or every third bond and
  // the whole second batch (mixed batches take the masked vector path, as does an all-broken one).
  const bool with_broken = GENERATE(false, true);
  INFO("with broken bonds: " << with_broken);
  constexpr std::size_t nb = 3 * kBatch + 3, np = nb + 1;  // + a scalar tail
  std::vector<Real> x(np), y(np), z(np), vx(np), vy(np), vz(np), wx(np), wy(np), wz(np), r(np);
  std::uint64_t s = 12345;
  auto rnd = [&] {
    s = s * 6364136223846793005ull + 1442695040888963407ull;
    return static_cast<Real>(static_cast<double>(s >> 11) * (1.0 / 9007199254740992.0)) - 0.5;
  };
  for (std::size_t k = 0; k < np; ++k) {
    x[k] = 0.003 * static_cast<Real>(k) + 1e-4 * rnd(), y[k] = 2e-4 * rnd(), z[k] = 2e-4 * rnd();
    vx[k] = 0.02 * rnd(), vy[k] = 0.02 * rnd(), vz[k] = 0.02 * rnd();
    wx[k] = 5 * rnd(), wy[k] = 5 * rnd(), wz[k] = 5 * rnd(), r[k] = 1.5e-3 + 1e-4 * rnd();
  }
  struct Bonds {
    std::vector<Index> i, j;
    std::vector<BondKind> kind;
    std::vector<std::uint8_t> intact;
    std::vector<Real> kn, ks, mu, rb, sn, ss, fn, fsx, fsy, fsz, mn, msx, msy, msz, nx, ny, nz, fx, fy, fz, tix, tiy,
        tiz, tjx, tjy, tjz, ov, el, sl;
    std::vector<BreakMode> mode;
    BondView view() {
      return {i.size(),   i.data(),   j.data(),   kind.data(), intact.data(), kn.data(),  ks.data(),
              mu.data(),  rb.data(),  sn.data(),  ss.data(),   fn.data(),     fsx.data(), fsy.data(),
              fsz.data(), mn.data(),  msx.data(), msy.data(),  msz.data(),    nx.data(),  ny.data(),
              nz.data(),  fx.data(),  fy.data(),  fz.data(),   tix.data(),    tiy.data(), tiz.data(),
              tjx.data(), tjy.data(), tjz.data(), ov.data(),   el.data(),     sl.data(),  mode.data()};
    }
  } a;
  for (std::size_t k = 0; k < nb; ++k) {
    a.i.push_back(static_cast<Index>(k)), a.j.push_back(static_cast<Index>(k + 1));
    const bool broken = with_broken && (k % 3 == 1 || (k >= kBatch && k < 2 * kBatch));
    a.kind.push_back(BondKind::parallel), a.intact.push_back(broken ? 0 : 1), a.mode.push_back(BreakMode::none);
    a.kn.push_back(3.2e12), a.ks.push_back(2.1e12), a.mu.push_back(0.5), a.rb.push_back(1e-3 * (1 + 0.2 * rnd()));
    a.sn.push_back(1e100), a.ss.push_back(1e100), a.fn.push_back(5 * rnd()), a.mn.push_back(1e-3 * rnd());
    for (auto* v : {&a.fsx, &a.fsy, &a.fsz, &a.msx, &a.msy, &a.msz, &a.nx,  &a.ny, &a.nz, &a.fx, &a.fy,
                    &a.fz,  &a.tix, &a.tiy, &a.tiz, &a.tjx, &a.tjy, &a.tjz, &a.ov, &a.el, &a.sl})
      v->push_back(0);
  }
  Bonds b = a;
  const BodyView body{x.data(),  y.data(),  z.data(),  vx.data(), vy.data(),
                      vz.data(), wx.data(), wy.data(), wz.data(), r.data()};
  for (int step = 0; step < 5; ++step) {
    compute_bond_forces<true>(BlockRange{0, nb}, body, a.view(), 1e-6);
    compute_bond_forces_simd<true>(BlockRange{0, nb}, body, b.view(), 1e-6);
  }
  // bit for bit (memcmp: -0.0 and +0.0 differ), every output and history column
  auto same_bits = [](const std::vector<Real>& p, const std::vector<Real>& q) {
    return p.size() == q.size() && std::memcmp(p.data(), q.data(), p.size() * sizeof(Real)) == 0;
  };
  const std::vector<Real> Bonds::*cols[] = {
      &Bonds::fx,  &Bonds::fy, &Bonds::fz,  &Bonds::tix, &Bonds::tiy, &Bonds::tiz, &Bonds::tjx, &Bonds::tjy,
      &Bonds::tjz, &Bonds::mn, &Bonds::msx, &Bonds::msy, &Bonds::msz, &Bonds::fn,  &Bonds::fsx, &Bonds::fsy,
      &Bonds::fsz, &Bonds::nx, &Bonds::ny,  &Bonds::nz,  &Bonds::ov,  &Bonds::el,  &Bonds::sl};
  for (std::size_t q = 0; q < std::size(cols); ++q) {
    INFO("column " << q);
    CHECK(same_bits(a.*cols[q], b.*cols[q]));
  }
  Real fmax = 0;
  for (Real f : a.fx) fmax = std::max(fmax, std::fabs(f));
  CHECK(fmax > 0);  // the bonds do carry load
}
