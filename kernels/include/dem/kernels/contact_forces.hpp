// Ball-ball contact forces over a half pair list with a ContactLaw (contact_models.hpp; docs/model.md
// §4.1, §4.3, §4.14, §4.15).
// One pass writes per-pair force and torques; the per-particle gather (gather.hpp) sums them in a
// fixed order, so no atomics are needed and results do not depend on the thread count.
#pragma once
#include <cstddef>
#include "dem/kernels/contact_models.hpp"
#include "dem/kernels/exec.hpp"

namespace dem::kernels {

/// Read-only particle state seen by the contact kernels. SI units.
struct BodyView {
  const Real *x, *y, *z;     // position [m]
  const Real *vx, *vy, *vz;  // velocity at t - dt/2 [m/s]
  const Real *wx, *wy, *wz;  // spin at t - dt/2 [rad/s]
  const Real *r;             // radius [m]
};

/// The half pair list (i < j, store indices) with per-pair constants, shear history and outputs.
/// Convention: A = i, B = j; n points from i to j; stored forces act on j (i receives the negative).
struct PairView {
  std::size_t n_pairs = 0;
  const Index *i, *j;
  ConstantColumns constants;  // the law's per-pair constants (set at rebuild), ContactLaw::load
  Real *fs_x, *fs_y, *fs_z;   // history: elastic shear force on j [N]
  Real *n_x, *n_y, *n_z;      // history: contact normal of the previous step (0 if new)
  Real *f_x, *f_y, *f_z;      // output: total force on j [N]
  Real *ti_x, *ti_y, *ti_z;   // output: moment on i [N m]
  Real *tj_x, *tj_y, *tj_z;   // output: moment on j [N m]
  Real *overlap;              // output: U_n [m] (< 0 means not touching)
  Real *e_elastic;            // output: spring energy [J] (only if energy)
  Real *e_slip;               // output: friction dissipation this step [J] (only if energy)
  Real *e_visc;               // output: dashpot dissipation this step [J] (only if energy+viscous or rolling)
  Real *mr_x = nullptr, *mr_y = nullptr, *mr_z = nullptr;  // history: rolling spring torque on j [N m] (rolling)
};

/// Compile-time feature set of the contact kernel: a scene pays only for what it enables.
template <bool Rotation, bool Viscous, bool Energy> struct ContactFeatures {
  static constexpr bool has_rotation = Rotation;
  static constexpr bool has_viscous = Viscous;
  static constexpr bool has_energy = Energy;
};

namespace detail {

/// Evaluates lanes [c, c + lanes(T)) of the pair list with the contact law `Law`.
/// Cost (linear): 20 gathers, ~150 flops, 4 sqrt, 1 sincos; rolling adds 6 loads, ~80 flops, 2 sqrt.
template <class Law, class Features, class T> [[gnu::flatten]] inline void pair_lanes(std::size_t c, const BodyView &b,
                                                                                      const PairView &p, Real dt,
                                                                                      bool no_tension) noexcept {
  static_assert(Features::has_rotation || !Law::has_rolling, "rolling resistance needs rotation");
  const auto ii = load_index<T>(p.i + c);  // widened once, reused by all 20 gathers
  const auto jj = load_index<T>(p.j + c);
  const Vec3<T> xi{gather<T>(b.x, ii), gather<T>(b.y, ii), gather<T>(b.z, ii)};
  const Vec3<T> xj{gather<T>(b.x, jj), gather<T>(b.y, jj), gather<T>(b.z, jj)};
  const T ri = gather<T>(b.r, ii);
  const T rj = gather<T>(b.r, jj);
  const Vec3<T> dx = xj - xi;
  const T d2 = dot(dx, dx);
  const T d = vsqrt(d2);
  const auto has_d = d > T(0);
  const T inv_d = select(has_d, T(1) / select(has_d, d, T(1)), T(0));
  const Vec3<T> n{dx.x * inv_d, dx.y * inv_d, dx.z * inv_d};
  const T u_n = ri + rj - d;
  const auto active = (u_n >= T(0)) && has_d;
  store<T>(p.overlap + c, u_n);

  // Lever arms: x_c - x_i = l_i n, x_c - x_j = -l_j n (contact point mid-overlap).
  const T l_i = ri - T(0.5) * u_n;
  const T l_j = rj - T(0.5) * u_n;

  // Relative velocity of j's surface point with respect to i's at x_c.
  Vec3<T> v{gather<T>(b.vx, jj) - gather<T>(b.vx, ii), gather<T>(b.vy, jj) - gather<T>(b.vy, ii),
            gather<T>(b.vz, jj) - gather<T>(b.vz, ii)};
  T phi = T(0);
  Vec3<T> w_r{T(0), T(0), T(0)};  // rolling part of the relative spin w_j - w_i (rolling only)
  if constexpr (Features::has_rotation) {
    const Vec3<T> wi{gather<T>(b.wx, ii), gather<T>(b.wy, ii), gather<T>(b.wz, ii)};
    const Vec3<T> wj{gather<T>(b.wx, jj), gather<T>(b.wy, jj), gather<T>(b.wz, jj)};
    const Vec3<T> w_sum{l_i * wi.x + l_j * wj.x, l_i * wi.y + l_j * wj.y, l_i * wi.z + l_j * wj.z};
    v = v - cross(w_sum, n);  // wj x (-l_j n) - wi x (l_i n) = -(l_i wi + l_j wj) x n
    phi = T(0.5) * dot(wi + wj, n) * T(dt);
    if constexpr (Law::has_rolling) {
      const Vec3<T> w_rel = wj - wi;
      const T w_n = dot(w_rel, n);
      w_r = Vec3<T>{w_rel.x - w_n * n.x, w_rel.y - w_n * n.y, w_rel.z - w_n * n.z};
    }
  }
  const T v_n = dot(v, n);
  const Vec3<T> v_s{v.x - v_n * n.x, v.y - v_n * n.y, v.z - v_n * n.z};

  // Shear (and rolling) history into the new plane, then the law's update.
  Vec3<T> fs{load<T>(p.fs_x + c), load<T>(p.fs_y + c), load<T>(p.fs_z + c)};
  const Vec3<T> n_old{load<T>(p.n_x + c), load<T>(p.n_y + c), load<T>(p.n_z + c)};
  Vec3<T> m_k{T(0), T(0), T(0)};
  if constexpr (Law::has_rolling) {
    T s_phi, c_phi;
    vsincos(phi, s_phi, c_phi);
    rotate_shear(fs, n_old, n, s_phi, c_phi);
    m_k = Vec3<T>{load<T>(p.mr_x + c), load<T>(p.mr_y + c), load<T>(p.mr_z + c)};
    rotate_shear(m_k, n_old, n, s_phi, c_phi);
  } else {
    rotate_shear(fs, n_old, n, phi);
  }
  // The constants are loaded where they are first used: loaded up front they stay live across the
  // gathers and spill (callgrind: +0.7 % instructions per step in the pair kernel).
  const auto k = Law::template load<T>(p.constants, c);
  const ContactForce<T> cf =
      contact_force<typename Law::model_type, Features::has_viscous>(k.model, u_n, v_n, v_s, fs, dt, no_tension);

  const T zero(0);
  // Inactive pairs carry nothing and forget their history (docs/model.md §4.1: history deleted).
  fs = Vec3<T>{select(active, fs.x, zero), select(active, fs.y, zero), select(active, fs.z, zero)};
  store<T>(p.fs_x + c, fs.x);
  store<T>(p.fs_y + c, fs.y);
  store<T>(p.fs_z + c, fs.z);
  store<T>(p.n_x + c, select(active, n.x, zero));
  store<T>(p.n_y + c, select(active, n.y, zero));
  store<T>(p.n_z + c, select(active, n.z, zero));

  const Vec3<T> ft{fs.x + cf.f_visc.x, fs.y + cf.f_visc.y, fs.z + cf.f_visc.z};
  const T fn_a = select(active, cf.f_n, zero);
  store<T>(p.f_x + c, select(active, fn_a * n.x + ft.x, zero));
  store<T>(p.f_y + c, select(active, fn_a * n.y + ft.y, zero));
  store<T>(p.f_z + c, select(active, fn_a * n.z + ft.z, zero));
  [[maybe_unused]] T e_roll_el(0), e_roll_slip(0), e_roll_visc(0);
  if constexpr (Features::has_rotation) {
    const Vec3<T> nxf = cross(n, ft);  // moment of the force on j about its centre is -l_j n x F
    if constexpr (Law::has_rolling) {
      const auto r = Law::rolling_type::torque(k.rolling, cf.spring.k_t, cf.spring.f_n, w_r, m_k, dt);
      m_k = Vec3<T>{select(active, m_k.x, zero), select(active, m_k.y, zero), select(active, m_k.z, zero)};
      store<T>(p.mr_x + c, m_k.x), store<T>(p.mr_y + c, m_k.y), store<T>(p.mr_z + c, m_k.z);
      store<T>(p.ti_x + c, select(active, -l_i * nxf.x - r.m.x, zero));
      store<T>(p.ti_y + c, select(active, -l_i * nxf.y - r.m.y, zero));
      store<T>(p.ti_z + c, select(active, -l_i * nxf.z - r.m.z, zero));
      store<T>(p.tj_x + c, select(active, -l_j * nxf.x + r.m.x, zero));
      store<T>(p.tj_y + c, select(active, -l_j * nxf.y + r.m.y, zero));
      store<T>(p.tj_z + c, select(active, -l_j * nxf.z + r.m.z, zero));
      e_roll_el = r.e_elastic, e_roll_slip = r.e_slip, e_roll_visc = r.e_visc;
    } else {
      store<T>(p.ti_x + c, select(active, -l_i * nxf.x, zero));
      store<T>(p.ti_y + c, select(active, -l_i * nxf.y, zero));
      store<T>(p.ti_z + c, select(active, -l_i * nxf.z, zero));
      store<T>(p.tj_x + c, select(active, -l_j * nxf.x, zero));
      store<T>(p.tj_y + c, select(active, -l_j * nxf.y, zero));
      store<T>(p.tj_z + c, select(active, -l_j * nxf.z, zero));
    }
  }
  if constexpr (Features::has_energy) {
    using Model = typename Law::model_type;
    T e_el = Model::elastic_energy(k.model, cf.spring, u_n, fs);
    T e_slip = cf.e_slip;
    if constexpr (Law::has_rolling) e_el = e_el + e_roll_el, e_slip = e_slip + e_roll_slip;
    store<T>(p.e_elastic + c, select(active, e_el, zero));
    store<T>(p.e_slip + c, select(active, e_slip, zero));
    if constexpr (Features::has_viscous && Law::has_rolling)
      store<T>(p.e_visc + c, select(active, cf.e_visc + e_roll_visc, zero));
    else if constexpr (Features::has_viscous) store<T>(p.e_visc + c, select(active, cf.e_visc, zero));
    else if constexpr (Law::has_rolling) store<T>(p.e_visc + c, select(active, e_roll_visc, zero));
  }
}

}  // namespace detail

/// Computes lanes [r.begin, r.end) of the pair list with contact law `Law` (a ContactLaw): SIMD
/// batches plus a scalar tail. `Path` is SimdTag or ScalarTag. dt [s]. no_tension: clip the viscous
/// normal force (viscous only).
template <class Law, class Features, class Path = SimdTag>
inline void compute_contact_forces(BlockRange r, const BodyView &b, const PairView &p, Real dt,
                                   bool no_tension = false) noexcept {
  std::size_t c = r.begin;
  if constexpr (std::is_same_v<Path, SimdTag>) {
    for (; c + kBatch <= r.end; c += kBatch) detail::pair_lanes<Law, Features, RealBatch>(c, b, p, dt, no_tension);
  }
  for (; c < r.end; ++c) detail::pair_lanes<Law, Features, Real>(c, b, p, dt, no_tension);
}

}  // namespace dem::kernels
