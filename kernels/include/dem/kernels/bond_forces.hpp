// Bond force laws over a bond list: contact bonds (docs/model.md §4.4) and Potyondy & Cundall (2004)
// parallel bonds (§4.5), with the breakage test. Scalar kernels (bonds are few next to contacts).
// One pass writes per-bond force and moments; a per-particle gather over a CSR-by-particle index
// sums them in a fixed order, so no atomics are needed and results do not depend on the thread count.
#pragma once
#include <cmath>
#include <cstddef>
#include <cstdint>
#include "dem/kernels/contact_forces.hpp"
#include "dem/kernels/contact_models.hpp"
#include "dem/kernels/exec.hpp"

namespace dem::kernels {

/// Bond kinds. A contact bond owns its pair for life (the pair is excluded from the neighbour list);
/// a parallel bond acts in parallel with the ordinary linear contact of the pair list.
enum class BondKind : std::uint8_t { contact = 0, parallel = 1 };
/// Breakage modes (dominant stress term at failure).
enum class BreakMode : std::uint8_t { none = 0, tension = 1, shear = 2, bending = 3, twisting = 4 };

/// A bond list (SoA), A = i, B = j (current store indices), n from i to j; outputs act like PairView:
/// force on j (i receives the negative), moment on i, moment on j. SI units.
/// Contact bond: k_n, k_s are the contact stiffnesses K_n, K_s [N/m]; strength_n, strength_s are
/// forces F_n^c, F_s^c [N]; mu is the friction used after breakage.
/// Parallel bond: k_n, k_s are k̄_n, k̄_s [Pa/m]; r_bar [m]; strength_n, strength_s are σ̄_c, τ̄_c [Pa].
struct BondView {
  std::size_t n_bonds = 0;
  const Index *i, *j;
  const BondKind* kind;
  std::uint8_t* is_intact;  // 1 intact, 0 broken (contact bond: now a frictional contact)
  const Real *k_n, *k_s, *mu, *r_bar, *strength_n, *strength_s;
  Real* fn_bar;              // history: parallel bond normal force F̄_n [N] (compression > 0)
  Real *fs_x, *fs_y, *fs_z;  // history: shear force on j [N] (contact bond F_s, or F̄_s)
  Real* mn_bar;              // history: twisting moment M̄_n on j [N m]
  Real *ms_x, *ms_y, *ms_z;  // history: bending moment M̄_s on j [N m]
  Real *n_x, *n_y, *n_z;     // history: normal of the previous step (0 before the first step)
  Real *f_x, *f_y, *f_z;     // output: force on j [N]
  Real *ti_x, *ti_y, *ti_z;  // output: moment on i [N m]
  Real *tj_x, *tj_y, *tj_z;  // output: moment on j [N m]
  Real* overlap;             // output: U_n [m]
  Real* e_elastic;           // output: strain energy [J]
  Real* e_slip;              // output: friction dissipation of this step [J] (broken contact bonds)
  BreakMode* mode;           // output of check_bond_breakage (none if it holds)
};

/// Disc-section properties of a parallel bond of radius r_bar: A = pi r², I = pi r⁴/4, J = pi r⁴/2.
struct BondSection {
  Real area, inertia, polar;
};
inline BondSection bond_section(Real r_bar) noexcept {
  constexpr Real pi = 3.14159265358979323846;
  const Real r2 = r_bar * r_bar;
  return {pi * r2, 0.25 * pi * r2 * r2, 0.5 * pi * r2 * r2};
}

namespace detail {
inline Real safe_half_sq_over(Real f2, Real k) noexcept { return k > 0 ? 0.5 * f2 / k : Real(0); }
}  // namespace detail

/// Force update of bonds [r.begin, r.end) at time t from positions at t and velocities at t - dt/2.
/// Contact bond, intact: F_n = K_n U_n (tension allowed), F_s incremental (rotate_shear, then
/// -K_s V_s dt), no Coulomb limit, no moment beyond the lever arm of F at x_c. Broken: the linear
/// contact of §4.1 (kernels::LinearSpring with the bond's K_n, K_s, mu: compression only, Coulomb
/// slip at mu F_n, nothing when U_n < 0), whatever the scene's contact law.
/// Parallel bond, intact: ΔF̄_n = -k̄_n A V_n dt (V_n on the mid-step normal, see below), ΔF̄_s = -k̄_s A V_s dt, ΔM̄_n =
/// -k̄_s J Δθ_n, ΔM̄_s = -k̄_n I Δθ_s after rotating F̄_s and M̄_s into the new plane. Broken: carries nothing. Cost per
/// bond: ~14 loads, ~250 flops, 2-3 sqrt, 1-2 sincos.
namespace detail {
/// The prologue of every SIMD bond-lane kernel below: the lanes' particle indices, the unit normal n
/// from i to j (0 where the centres coincide), the overlap u_n = R_i + R_j - d (stored: every branch
/// of the scalar kernel stores it) and the lever arms l = R - u_n / 2 from each centre to the contact
/// point. One definition, so the three kernels cannot drift apart (their bits must match the scalar
/// branches'); inlined, so it costs nothing.
template <class T> struct BondLaneGeometry {
  typename LaneIndex<T>::type ii, jj;
  Vec3<T> n;
  T u_n, l_i, l_j;
};
template <class T> [[gnu::always_inline]] inline BondLaneGeometry<T> bond_lane_geometry(std::size_t c,
                                                                                        const BodyView& b,
                                                                                        const BondView& p) noexcept {
  BondLaneGeometry<T> g;
  g.ii = load_index<T>(p.i + c);
  g.jj = load_index<T>(p.j + c);
  const auto &ii = g.ii, &jj = g.jj;
  const Vec3<T> dx{gather<T>(b.x, jj) - gather<T>(b.x, ii), gather<T>(b.y, jj) - gather<T>(b.y, ii),
                   gather<T>(b.z, jj) - gather<T>(b.z, ii)};
  const T ri = gather<T>(b.r, ii), rj = gather<T>(b.r, jj);
  const T d = vsqrt(dot(dx, dx));
  const auto has_d = d > T(0);
  const T inv_d = select(has_d, T(1) / select(has_d, d, T(1)), T(0));
  g.n = Vec3<T>{dx.x * inv_d, dx.y * inv_d, dx.z * inv_d};
  g.u_n = ri + rj - d;
  store<T>(p.overlap + c, g.u_n);
  g.l_i = ri - T(0.5) * g.u_n, g.l_j = rj - T(0.5) * g.u_n;
  return g;
}

/// The relative motion at the contact point of intact bond lanes (the kernels' second shared step):
/// the translational velocity difference v_tr = v_j - v_i; with rotation, the spins and the contact
/// point's velocity v = v_tr - (l_i w_i + l_j w_j) x n and the mid-step twist angle
/// phi = (w_i + w_j) . n dt / 2 of rotate_shear; the shear part v_s = v - (v . n) n.
template <class T> struct BondLaneMotion {
  Vec3<T> v_tr, v_s, wi{T(0), T(0), T(0)}, wj{T(0), T(0), T(0)};
  T phi = T(0);
};
template <bool Rotation, class T>
[[gnu::always_inline]] inline BondLaneMotion<T> bond_lane_motion(const BondLaneGeometry<T>& g, const BodyView& b,
                                                                 Real dt) noexcept {
  BondLaneMotion<T> m;
  const auto &ii = g.ii, &jj = g.jj;
  const Vec3<T>& n = g.n;
  m.v_tr = Vec3<T>{gather<T>(b.vx, jj) - gather<T>(b.vx, ii), gather<T>(b.vy, jj) - gather<T>(b.vy, ii),
                   gather<T>(b.vz, jj) - gather<T>(b.vz, ii)};
  Vec3<T> v = m.v_tr;
  if constexpr (Rotation) {
    m.wi = Vec3<T>{gather<T>(b.wx, ii), gather<T>(b.wy, ii), gather<T>(b.wz, ii)};
    m.wj = Vec3<T>{gather<T>(b.wx, jj), gather<T>(b.wy, jj), gather<T>(b.wz, jj)};
    const Vec3<T> w_sum{g.l_i * m.wi.x + g.l_j * m.wj.x, g.l_i * m.wi.y + g.l_j * m.wj.y,
                        g.l_i * m.wi.z + g.l_j * m.wj.z};
    v = v - cross(w_sum, n);
    m.phi = T(0.5) * dot(m.wi + m.wj, n) * T(dt);
  }
  const T v_n = dot(v, n);
  m.v_s = Vec3<T>{v.x - v_n * n.x, v.y - v_n * n.y, v.z - v_n * n.z};
  return m;
}

/// SIMD lanes [c, c + lanes) of intact contact bonds (the membrane's): the same arithmetic as the
/// scalar intact-contact branch below, so a bond gives the same result on either path up to the
/// order-independent lane evaluation. ~20 gathers, ~120 flops, 3 sqrt per lane.
template <bool Rotation, class T>
[[gnu::flatten]] inline void intact_contact_bond_lanes(std::size_t c, const BodyView& b, const BondView& p,
                                                       Real dt) noexcept {
  const BondLaneGeometry<T> g = bond_lane_geometry<T>(c, b, p);
  const Vec3<T>& n = g.n;
  const T &u_n = g.u_n, &l_i = g.l_i, &l_j = g.l_j;
  const BondLaneMotion<T> mo = bond_lane_motion<Rotation>(g, b, dt);
  const Vec3<T>& v_s = mo.v_s;
  T phi(0);  // a literal zero without rotation, so that the compiler folds rotate_shear's twist away
  if constexpr (Rotation) phi = mo.phi;
  Vec3<T> fs{load<T>(p.fs_x + c), load<T>(p.fs_y + c), load<T>(p.fs_z + c)};
  rotate_shear(fs, Vec3<T>{load<T>(p.n_x + c), load<T>(p.n_y + c), load<T>(p.n_z + c)}, n, phi);
  const T k_n = load<T>(p.k_n + c), k_s = load<T>(p.k_s + c);
  const T kdt = k_s * T(dt);
  fs = Vec3<T>{fs.x - kdt * v_s.x, fs.y - kdt * v_s.y, fs.z - kdt * v_s.z};
  const T fn = k_n * u_n;
  const T zero(0);
  const auto kn_pos = k_n > zero, ks_pos = k_s > zero;
  const T e_el = select(kn_pos, T(0.5) * fn * fn / select(kn_pos, k_n, T(1)), zero) +
                 select(ks_pos, T(0.5) * dot(fs, fs) / select(ks_pos, k_s, T(1)), zero);
  store<T>(p.fs_x + c, fs.x), store<T>(p.fs_y + c, fs.y), store<T>(p.fs_z + c, fs.z);
  store<T>(p.n_x + c, n.x), store<T>(p.n_y + c, n.y), store<T>(p.n_z + c, n.z);
  store<T>(p.f_x + c, fn * n.x + fs.x), store<T>(p.f_y + c, fn * n.y + fs.y), store<T>(p.f_z + c, fn * n.z + fs.z);
  if constexpr (Rotation) {
    const Vec3<T> nxf = cross(n, fs);
    store<T>(p.ti_x + c, -l_i * nxf.x), store<T>(p.ti_y + c, -l_i * nxf.y), store<T>(p.ti_z + c, -l_i * nxf.z);
    store<T>(p.tj_x + c, -l_j * nxf.x), store<T>(p.tj_y + c, -l_j * nxf.y), store<T>(p.tj_z + c, -l_j * nxf.z);
  }
  store<T>(p.e_elastic + c, e_el);
  store<T>(p.e_slip + c, zero);
}

template <class T> inline T safe_half_sq_over_v(const T& f2, const T& k) noexcept {
  const auto pos = k > T(0);
  return select(pos, T(0.5) * f2 / select(pos, k, T(1)), T(0));
}

/// SIMD lanes [c, c + lanes) of parallel bonds (the cemented sample's): the same arithmetic as the
/// scalar parallel branches below, lane by lane. ~26 gathers, ~300 flops, 3 sqrt, 1 sincos.
/// Masked = false: every lane intact. Masked = true: a batch of intact and broken parallel bonds (a
/// sheared sample breaks them all over the list, and at 12 MPa most break in confinement: without it
/// nearly every batch took the scalar path). A broken lane computes the intact law and discards it: it
/// stores what the scalar branch stores (the overlap; zero force, moments, shear force, normal and
/// energy, the same expressions on zeros, so the same bits, signed zeros included) and leaves F̄_n,
/// M̄_n, M̄_s as they are.
template <bool Rotation, bool Masked, class T>
[[gnu::flatten]] inline void parallel_bond_lanes(std::size_t c, const BodyView& b, const BondView& p,
                                                 Real dt) noexcept {
  constexpr Real pi = 3.14159265358979323846;
  [[maybe_unused]] mask_t<T> on{};
  if constexpr (Masked) {
    alignas(64) Real flag[lanes_of<T>];
    for (std::size_t l = 0; l < lanes_of<T>; ++l) flag[l] = p.is_intact[c + l] != 0 ? Real(1) : Real(0);
    on = load<T>(flag) > T(0);
  }
  // keep(a, b): a on the intact lanes, b on the broken ones (a alone without a mask)
  const auto keep = [&](const T& a, const T& alt) {
    if constexpr (Masked) return select(on, a, alt);
    else return (void)alt, a;
  };
  const BondLaneGeometry<T> g = bond_lane_geometry<T>(c, b, p);
  const Vec3<T>& n = g.n;
  const T &l_i = g.l_i, &l_j = g.l_j;
  const BondLaneMotion<T> mo = bond_lane_motion<Rotation>(g, b, dt);
  const Vec3<T>&v_tr = mo.v_tr, &v_s = mo.v_s, &wi = mo.wi, &wj = mo.wj;
  T phi(0);  // as in the contact-bond lanes
  if constexpr (Rotation) phi = mo.phi;
  const Vec3<T> n_old{load<T>(p.n_x + c), load<T>(p.n_y + c), load<T>(p.n_z + c)};
  const T rb = load<T>(p.r_bar + c), kn_bar = load<T>(p.k_n + c), ks_bar = load<T>(p.k_s + c);
  const T r2 = rb * rb;
  const T area = T(pi) * r2, inertia = T(0.25 * pi) * r2 * r2, polar = T(0.5 * pi) * r2 * r2;
  const T kn_a = kn_bar * area, ks_a = ks_bar * area, kn_i = kn_bar * inertia, ks_j = ks_bar * polar;
  T s_phi, c_phi;
  vsincos(phi, s_phi, c_phi);
  Vec3<T> fs{load<T>(p.fs_x + c), load<T>(p.fs_y + c), load<T>(p.fs_z + c)};
  rotate_shear(fs, n_old, n, s_phi, c_phi);
  const Vec3<T> n_sum{n_old.x + n.x, n_old.y + n.y, n_old.z + n.z};
  const T n_sum2 = dot(n_sum, n_sum);
  const auto use_mid = (dot(n_old, n_old) > T(0)) & (n_sum2 > T(0));
  const T inv_s = T(1) / vsqrt(select(use_mid, n_sum2, T(1)));
  const Vec3<T> n_mid{select(use_mid, inv_s * n_sum.x, n.x), select(use_mid, inv_s * n_sum.y, n.y),
                      select(use_mid, inv_s * n_sum.z, n.z)};
  const T fn_old = load<T>(p.fn_bar + c);
  T fn = fn_old - kn_a * dot(v_tr, n_mid) * T(dt);
  const T ksdt = ks_a * T(dt);
  fs = Vec3<T>{fs.x - ksdt * v_s.x, fs.y - ksdt * v_s.y, fs.z - ksdt * v_s.z};
  const T zero(0);
  T mn(0);
  Vec3<T> ms{T(0), T(0), T(0)}, m{T(0), T(0), T(0)};
  if constexpr (Rotation) {
    const Vec3<T> ms_old{load<T>(p.ms_x + c), load<T>(p.ms_y + c), load<T>(p.ms_z + c)};
    ms = ms_old;
    rotate_shear(ms, n_old, n, s_phi, c_phi);
    const Vec3<T> dth{(wj.x - wi.x) * T(dt), (wj.y - wi.y) * T(dt), (wj.z - wi.z) * T(dt)};
    const T dth_n = dot(dth, n);
    const Vec3<T> dth_s{dth.x - dth_n * n.x, dth.y - dth_n * n.y, dth.z - dth_n * n.z};
    const T mn_old = load<T>(p.mn_bar + c);
    mn = mn_old - ks_j * dth_n;
    ms = Vec3<T>{ms.x - kn_i * dth_s.x, ms.y - kn_i * dth_s.y, ms.z - kn_i * dth_s.z};
    store<T>(p.mn_bar + c, keep(mn, mn_old));
    store<T>(p.ms_x + c, keep(ms.x, ms_old.x)), store<T>(p.ms_y + c, keep(ms.y, ms_old.y)),
        store<T>(p.ms_z + c, keep(ms.z, ms_old.z));
    m = Vec3<T>{keep(mn * n.x + ms.x, zero), keep(mn * n.y + ms.y, zero), keep(mn * n.z + ms.z, zero)};
  }
  store<T>(p.fn_bar + c, keep(fn, fn_old));
  const T e_el = keep(safe_half_sq_over_v(fn * fn, kn_a) + safe_half_sq_over_v(dot(fs, fs), ks_a) +
                          safe_half_sq_over_v(mn * mn, ks_j) + safe_half_sq_over_v(dot(ms, ms), kn_i),
                      zero);
  if constexpr (Masked) {  // a broken lane carries nothing
    fn = select(on, fn, zero);
    fs = Vec3<T>{select(on, fs.x, zero), select(on, fs.y, zero), select(on, fs.z, zero)};
  }
  store<T>(p.fs_x + c, fs.x), store<T>(p.fs_y + c, fs.y), store<T>(p.fs_z + c, fs.z);
  store<T>(p.n_x + c, keep(n.x, zero)), store<T>(p.n_y + c, keep(n.y, zero)), store<T>(p.n_z + c, keep(n.z, zero));
  store<T>(p.f_x + c, fn * n.x + fs.x), store<T>(p.f_y + c, fn * n.y + fs.y), store<T>(p.f_z + c, fn * n.z + fs.z);
  if constexpr (Rotation) {
    const Vec3<T> nxf = cross(n, fs);
    store<T>(p.ti_x + c, -l_i * nxf.x - m.x), store<T>(p.ti_y + c, -l_i * nxf.y - m.y),
        store<T>(p.ti_z + c, -l_i * nxf.z - m.z);
    store<T>(p.tj_x + c, -l_j * nxf.x + m.x), store<T>(p.tj_y + c, -l_j * nxf.y + m.y),
        store<T>(p.tj_z + c, -l_j * nxf.z + m.z);
  }
  store<T>(p.e_elastic + c, e_el);
  store<T>(p.e_slip + c, T(0));
}
/// SIMD lanes [c, c + lanes) of broken parallel bonds: they carry nothing; the geometry only, for the
/// overlap and the lever arms of the (zero) moments, and the stores of the scalar branch (the same
/// expressions on zeros, so the same bits). ~8 gathers, ~30 flops, 1 sqrt.
template <bool Rotation, class T>
[[gnu::flatten]] inline void broken_parallel_bond_lanes(std::size_t c, const BodyView& b, const BondView& p) noexcept {
  const BondLaneGeometry<T> g = bond_lane_geometry<T>(c, b, p);
  const Vec3<T>& n = g.n;
  const T zero(0);
  const Vec3<T> fs{zero, zero, zero};
  const T fn = zero;
  store<T>(p.fs_x + c, zero), store<T>(p.fs_y + c, zero), store<T>(p.fs_z + c, zero);
  store<T>(p.n_x + c, zero), store<T>(p.n_y + c, zero), store<T>(p.n_z + c, zero);
  store<T>(p.f_x + c, fn * n.x + fs.x), store<T>(p.f_y + c, fn * n.y + fs.y), store<T>(p.f_z + c, fn * n.z + fs.z);
  if constexpr (Rotation) {
    const T &l_i = g.l_i, &l_j = g.l_j;
    const Vec3<T> nxf = cross(n, fs);
    store<T>(p.ti_x + c, -l_i * nxf.x - zero), store<T>(p.ti_y + c, -l_i * nxf.y - zero),
        store<T>(p.ti_z + c, -l_i * nxf.z - zero);
    store<T>(p.tj_x + c, -l_j * nxf.x + zero), store<T>(p.tj_y + c, -l_j * nxf.y + zero),
        store<T>(p.tj_z + c, -l_j * nxf.z + zero);
  }
  store<T>(p.e_elastic + c, zero);
  store<T>(p.e_slip + c, zero);
}
}  // namespace detail

template <bool Rotation>
inline void compute_bond_forces(BlockRange r, const BodyView& b, const BondView& p, Real dt) noexcept;

/// Bonds [r.begin, r.end): full SIMD batches of intact contact bonds, and of parallel bonds intact or
/// broken (all broken: the geometry only), take the vector path, all others (and tails) the scalar one. Which path a
/// bond takes depends only on the bond list (kinds and intact flags), never on threads.
template <bool Rotation>
inline void compute_bond_forces_simd(BlockRange r, const BodyView& b, const BondView& p, Real dt) noexcept {
  std::size_t c = r.begin;
  while (c + kBatch <= r.end) {
    bool all_contact = true, all_parallel = true, all_parallel_kind = true, all_broken = true;
    for (std::size_t l = 0; l < kBatch; ++l) {
      const bool intact = p.is_intact[c + l] != 0, parallel = p.kind[c + l] == BondKind::parallel;
      all_contact = all_contact && intact && p.kind[c + l] == BondKind::contact;
      all_parallel = all_parallel && intact && parallel;
      all_parallel_kind = all_parallel_kind && parallel;
      all_broken = all_broken && !intact;
    }
    if (all_contact) detail::intact_contact_bond_lanes<Rotation, RealBatch>(c, b, p, dt);
    else if (all_parallel) detail::parallel_bond_lanes<Rotation, false, RealBatch>(c, b, p, dt);
    else if (all_parallel_kind && all_broken) detail::broken_parallel_bond_lanes<Rotation, RealBatch>(c, b, p);
    else if (all_parallel_kind) detail::parallel_bond_lanes<Rotation, true, RealBatch>(c, b, p, dt);
    else compute_bond_forces<Rotation>(BlockRange{c, c + kBatch}, b, p, dt);
    c += kBatch;
  }
  compute_bond_forces<Rotation>(BlockRange{c, r.end}, b, p, dt);
}

template <bool Rotation>
inline void compute_bond_forces(BlockRange r, const BodyView& b, const BondView& p, Real dt) noexcept {
  using V3 = Vec3<Real>;
  for (std::size_t c = r.begin; c < r.end; ++c) {
    const Index a = p.i[c], q = p.j[c];
    const V3 dx{b.x[q] - b.x[a], b.y[q] - b.y[a], b.z[q] - b.z[a]};
    const Real d = std::sqrt(dot(dx, dx));
    const Real inv_d = d > 0 ? 1 / d : Real(0);
    const V3 n{dx.x * inv_d, dx.y * inv_d, dx.z * inv_d};
    const Real u_n = b.r[a] + b.r[q] - d;
    p.overlap[c] = u_n;
    const Real l_i = b.r[a] - 0.5 * u_n, l_j = b.r[q] - 0.5 * u_n;  // x_c - x_i = l_i n, x_c - x_j = -l_j n
    const V3 v_tr{b.vx[q] - b.vx[a], b.vy[q] - b.vy[a], b.vz[q] - b.vz[a]};
    V3 v = v_tr;
    V3 wi{0, 0, 0}, wj{0, 0, 0};
    Real phi = 0;
    if constexpr (Rotation) {
      wi = V3{b.wx[a], b.wy[a], b.wz[a]};
      wj = V3{b.wx[q], b.wy[q], b.wz[q]};
      const V3 w_sum{l_i * wi.x + l_j * wj.x, l_i * wi.y + l_j * wj.y, l_i * wi.z + l_j * wj.z};
      v = v - cross(w_sum, n);
      phi = 0.5 * dot(wi + wj, n) * dt;
    }
    const Real v_n = dot(v, n);
    const V3 v_s{v.x - v_n * n.x, v.y - v_n * n.y, v.z - v_n * n.z};
    const V3 n_old{p.n_x[c], p.n_y[c], p.n_z[c]};
    const bool intact = p.is_intact[c] != 0;
    V3 fs{p.fs_x[c], p.fs_y[c], p.fs_z[c]};
    Real fn = 0, e_el = 0, e_slip = 0;
    V3 m{0, 0, 0};  // bond moment on j (parallel bond)
    bool active = true;
    if (p.kind[c] == BondKind::contact) {
      // Intact: the bond's springs, tension allowed, no slip. Broken: the linear contact law
      // (LinearSpring, as in the pair kernel) with the bond's K_n, K_s and mu.
      const LinearSpring::Constants<Real> law{p.k_n[c], p.k_s[c], p.mu[c], 0, 0};
      active = intact || u_n >= 0;
      rotate_shear(fs, n_old, n, phi);
      if (intact) {
        fs = V3{fs.x - law.k_s * dt * v_s.x, fs.y - law.k_s * dt * v_s.y, fs.z - law.k_s * dt * v_s.z};
        fn = law.k_n * u_n;
      } else {
        const ContactForce<Real> cf = contact_force<LinearSpring, false>(law, u_n, v_n, v_s, fs, dt, false);
        fn = cf.f_n, e_slip = cf.e_slip;
      }
      if (!active) fs = V3{0, 0, 0}, fn = 0, e_slip = 0;
      e_el = LinearSpring::elastic_energy(law, Springs<Real>{fn, law.k_s}, u_n, fs);
    } else if (intact) {
      const BondSection sec = bond_section(p.r_bar[c]);
      const Real kn_a = p.k_n[c] * sec.area, ks_a = p.k_s[c] * sec.area;
      const Real kn_i = p.k_n[c] * sec.inertia, ks_j = p.k_s[c] * sec.polar;
      Real s_phi, c_phi;
      vsincos(phi, s_phi, c_phi);
      rotate_shear(fs, n_old, n, s_phi, c_phi);
      // Normal increment from the centres' relative velocity on the mid-step normal (n_old + n)/|.|:
      // a rigid rotation by theta per step then adds exactly no separation (the chord is perpendicular
      // to the bisector), whereas v.n_new would add d (1 - cos theta) per step (spins add none: their
      // surface velocity is perpendicular to n).
      V3 n_mid = n;
      const V3 n_sum = n_old + n;
      const Real n_sum2 = dot(n_sum, n_sum);
      if (dot(n_old, n_old) > 0 && n_sum2 > 0) n_mid = (1 / std::sqrt(n_sum2)) * n_sum;
      fn = p.fn_bar[c] - kn_a * dot(v_tr, n_mid) * dt;
      fs = V3{fs.x - ks_a * dt * v_s.x, fs.y - ks_a * dt * v_s.y, fs.z - ks_a * dt * v_s.z};
      Real mn = 0;
      V3 ms{0, 0, 0};
      if constexpr (Rotation) {
        ms = V3{p.ms_x[c], p.ms_y[c], p.ms_z[c]};
        rotate_shear(ms, n_old, n, s_phi, c_phi);
        const V3 dth{(wj.x - wi.x) * dt, (wj.y - wi.y) * dt, (wj.z - wi.z) * dt};
        const Real dth_n = dot(dth, n);
        const V3 dth_s{dth.x - dth_n * n.x, dth.y - dth_n * n.y, dth.z - dth_n * n.z};
        mn = p.mn_bar[c] - ks_j * dth_n;
        ms = V3{ms.x - kn_i * dth_s.x, ms.y - kn_i * dth_s.y, ms.z - kn_i * dth_s.z};
        p.mn_bar[c] = mn;
        p.ms_x[c] = ms.x, p.ms_y[c] = ms.y, p.ms_z[c] = ms.z;
        m = V3{mn * n.x + ms.x, mn * n.y + ms.y, mn * n.z + ms.z};
      }
      p.fn_bar[c] = fn;
      e_el = detail::safe_half_sq_over(fn * fn, kn_a) + detail::safe_half_sq_over(dot(fs, fs), ks_a) +
             detail::safe_half_sq_over(mn * mn, ks_j) + detail::safe_half_sq_over(dot(ms, ms), kn_i);
    } else {
      active = false;
    }
    if (!active) fs = V3{0, 0, 0}, fn = 0;
    p.fs_x[c] = fs.x, p.fs_y[c] = fs.y, p.fs_z[c] = fs.z;
    p.n_x[c] = active ? n.x : 0, p.n_y[c] = active ? n.y : 0, p.n_z[c] = active ? n.z : 0;
    p.f_x[c] = fn * n.x + fs.x, p.f_y[c] = fn * n.y + fs.y, p.f_z[c] = fn * n.z + fs.z;
    if constexpr (Rotation) {
      const V3 nxf = cross(n, fs);  // lever-arm moments, as in contact_forces.hpp
      p.ti_x[c] = -l_i * nxf.x - m.x, p.ti_y[c] = -l_i * nxf.y - m.y, p.ti_z[c] = -l_i * nxf.z - m.z;
      p.tj_x[c] = -l_j * nxf.x + m.x, p.tj_y[c] = -l_j * nxf.y + m.y, p.tj_z[c] = -l_j * nxf.z + m.z;
    }
    p.e_elastic[c] = active ? e_el : 0;
    p.e_slip[c] = e_slip;
  }
}

/// Breakage test of bonds [r.begin, r.end) on the forces of this step (reads the state written by
/// compute_bond_forces, writes only p.mode[c]). Contact bond: tension if -F_n >= F_n^c, else shear if
/// |F_s| >= F_s^c. Parallel bond (P&C 2004): σ_max = -F̄_n/A + |M̄_s| R̄/I >= σ̄_c or
/// τ_max = |F̄_s|/A + |M̄_n| R̄/J >= τ̄_c; the mode is the dominant term of the failing (or, if both
/// fail, the more over-stressed) criterion: tension/bending, shear/twisting.
inline void check_bond_breakage(BlockRange r, const BondView& p) noexcept {
  for (std::size_t c = r.begin; c < r.end; ++c) {
    p.mode[c] = BreakMode::none;
    if (!p.is_intact[c]) continue;
    const Real fs = std::sqrt(p.fs_x[c] * p.fs_x[c] + p.fs_y[c] * p.fs_y[c] + p.fs_z[c] * p.fs_z[c]);
    if (p.kind[c] == BondKind::contact) {
      const Real fn = p.k_n[c] * p.overlap[c];
      if (-fn >= p.strength_n[c]) p.mode[c] = BreakMode::tension;
      else if (fs >= p.strength_s[c]) p.mode[c] = BreakMode::shear;
      continue;
    }
    const Real rb = p.r_bar[c];
    const BondSection sec = bond_section(rb);
    const Real ms = std::sqrt(p.ms_x[c] * p.ms_x[c] + p.ms_y[c] * p.ms_y[c] + p.ms_z[c] * p.ms_z[c]);
    const Real s_tension = -p.fn_bar[c] / sec.area, s_bending = ms * rb / sec.inertia;
    const Real t_shear = fs / sec.area, t_twist = std::fabs(p.mn_bar[c]) * rb / sec.polar;
    const Real sigma = s_tension + s_bending, tau = t_shear + t_twist;
    const bool fails_s = sigma >= p.strength_n[c], fails_t = tau >= p.strength_s[c];
    if (!fails_s && !fails_t) continue;
    const bool by_sigma = fails_s && (!fails_t || sigma * p.strength_s[c] >= tau * p.strength_n[c]);
    if (by_sigma) p.mode[c] = s_tension >= s_bending ? BreakMode::tension : BreakMode::bending;
    else p.mode[c] = t_shear >= t_twist ? BreakMode::shear : BreakMode::twisting;
  }
}

/// CSR of bonds by particle: entries [row[k], row[k+1]) of particle k, in bond order, as A then as B
/// (entry = bond index * 2 + (1 if the particle is B)).
struct BondAdjacency {
  const Index* row;
  const Index* entry;
};
/// Per-particle bond resultants (store-indexed).
struct BondResultantView {
  Real *fx, *fy, *fz, *tx, *ty, *tz;
};

/// Sums per-bond outputs per particle for particles [r.begin, r.end) in a fixed order and writes
/// them to `out` (assign). Thread-safe for disjoint ranges.
template <bool Rotation> inline void gather_bond_forces(BlockRange r, const BondAdjacency& a, const BondView& p,
                                                        const BondResultantView& out) noexcept {
  for (std::size_t k = r.begin; k < r.end; ++k) {
    Real fx = 0, fy = 0, fz = 0, tx = 0, ty = 0, tz = 0;
    for (Index e = a.row[k]; e < a.row[k + 1]; ++e) {
      const Index c = a.entry[e] >> 1;
      if (a.entry[e] & 1u) {
        fx += p.f_x[c], fy += p.f_y[c], fz += p.f_z[c];
        if constexpr (Rotation) tx += p.tj_x[c], ty += p.tj_y[c], tz += p.tj_z[c];
      } else {
        fx -= p.f_x[c], fy -= p.f_y[c], fz -= p.f_z[c];
        if constexpr (Rotation) tx += p.ti_x[c], ty += p.ti_y[c], tz += p.ti_z[c];
      }
    }
    out.fx[k] = fx, out.fy[k] = fy, out.fz[k] = fz;
    out.tx[k] = tx, out.ty[k] = ty, out.tz[k] = tz;
  }
}

}  // namespace dem::kernels
