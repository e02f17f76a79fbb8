// Leap-frog (central difference) integration with PFC local damping (docs/model.md §4.3, §4.6).
#pragma once
#include "dem/kernels/exec.hpp"
#include "dem/kernels/simd.hpp"

namespace dem::kernels {

/// State advanced by the integrator. Velocities are at half steps: v(t - dt/2) in, v(t + dt/2) out.
struct IntegrateView {
  Real *x, *y, *z, *vx, *vy, *vz;
  Real *wx, *wy, *wz;           // spin [rad/s]
  Real *rot_x, *rot_y, *rot_z;  // accumulated rotation vector sum(omega dt) [rad]
  const Real *fx, *fy, *fz;     // resultant force F(t) [N] (gravity and applied included)
  const Real *tx, *ty, *tz;     // resultant moment [N m]
  const Real *inv_m, *inv_i;    // 1/m [1/kg], 1/I [1/(kg m^2)]
  const Real *free_t, *free_r;  // 1 = free, 0 = fixed (velocity kept as prescribed)
  const Real *x0, *y0, *z0;     // positions at the last neighbour rebuild
  // Body forces, read only for the energy ledger: gravity m g and applied forces (may be null).
  const Real* mass = nullptr;
  const Real *ax = nullptr, *ay = nullptr, *az = nullptr;
  Real gx = 0, gy = 0, gz = 0;
  // Damping frame (docs/model.md D13): local damping acts against v - v_ref with v_ref =
  // (frame_dvr_dr x, frame_dvr_dr y, frame_vz0 + frame_dvz_dz z): the axial velocity field that the
  // platens impose and a uniform radial expansion about the z axis (a zero frame_dvr_dr selects the
  // variant without it). Zero (the default) is PFC's absolute-velocity damping, bit for bit (v - 0 = v).
  Real frame_vz0 = 0, frame_dvz_dz = 0, frame_dvr_dr = 0;
  // Applied moments (may be null), read only for the energy ledger.
  const Real *atx = nullptr, *aty = nullptr, *atz = nullptr;
  // The internal part of the applied arrays (bond forces/moments, may be null): their work is
  // reported separately (work_internal) because it is accounted as bond strain energy instead.
  const Real *ix = nullptr, *iy = nullptr, *iz = nullptr, *itx = nullptr, *ity = nullptr, *itz = nullptr;
};

/// Per-block outputs, combined serially in block order by the caller.
struct IntegrateStats {
  Real max_disp2 = 0;      // max squared displacement since the last rebuild [m^2]
  Real work_damping = 0;   // work done by local damping forces this step [J] (<= 0), if Energy
  Real kinetic = 0;        // kinetic energy at t from mid-step velocities [J], if Energy
  Real work_body = 0;      // work of gravity and applied forces/moments this step [J], if Energy
  Real work_internal = 0;  // the part of work_body done by internal (bond) applied loads [J], if Energy
};

namespace detail {
template <bool Rotation, bool Energy, bool Radial, class T>
inline void integrate_lanes(std::size_t i, const IntegrateView& s, Real dt, Real alpha, T& max_d2, T& w_damp, T& ke,
                            T& w_body, T& w_int) noexcept {
  const T h(dt), a(alpha), half(0.5);
  const T ft = load<T>(s.free_t + i);
  const T im = load<T>(s.inv_m + i);
  auto step_axis = [&](Real* xp, Real* vp, const Real* fp, const Real* x0p, const Real* ap, const Real* ip, Real g,
                       const T& v_ref) {
    const T v_old = load<T>(vp + i);
    const T f = load<T>(fp + i);
    const T f_damp = -a * vabs(f) * vsign(v_old - v_ref);  // Eq. local damping, sign of v(t - dt/2) - v_ref
    const T v_new = select(ft > T(0), v_old + (f + f_damp) * im * h, v_old);
    const T x_new = load<T>(xp + i) + v_new * h;
    store<T>(vp + i, v_new);
    store<T>(xp + i, x_new);
    const T d = x_new - load<T>(x0p + i);
    if constexpr (Energy) {
      const T v_mid = half * (v_old + v_new);
      const T m = select(im > T(0), T(1) / select(im > T(0), im, T(1)), T(0));
      w_damp += select(ft > T(0), f_damp * v_mid * h, T(0));
      ke += half * m * v_mid * v_mid;
      T f_body = load<T>(s.mass + i) * T(g);
      if (ap) f_body += load<T>(ap + i);
      w_body += select(ft > T(0), f_body * v_mid * h, T(0));
      if (ip) w_int += select(ft > T(0), load<T>(ip + i) * v_mid * h, T(0));
    }
    return d * d;
  };
  // (v_ref from x(t), y(t), z(t), read before the updates below)
  // (Radial: a compiled variant, so that the axial frame alone costs nothing more)
  T vx_ref(0), vy_ref(0);
  if constexpr (Radial) {
    vx_ref = T(s.frame_dvr_dr) * load<T>(s.x + i);
    vy_ref = T(s.frame_dvr_dr) * load<T>(s.y + i);
  }
  const T vz_ref = T(s.frame_vz0) + T(s.frame_dvz_dz) * load<T>(s.z + i);
  max_d2 = vmax(max_d2, step_axis(s.x, s.vx, s.fx, s.x0, s.ax, s.ix, s.gx, vx_ref) +
                            step_axis(s.y, s.vy, s.fy, s.y0, s.ay, s.iy, s.gy, vy_ref) +
                            step_axis(s.z, s.vz, s.fz, s.z0, s.az, s.iz, s.gz, vz_ref));
  if constexpr (Rotation) {
    const T fr = load<T>(s.free_r + i);
    const T ii = load<T>(s.inv_i + i);
    auto spin_axis = [&](Real* wp, Real* rp, const Real* tp, const Real* atp, const Real* itp) {
      const T w_old = load<T>(wp + i);
      const T t = load<T>(tp + i);
      const T t_damp = -a * vabs(t) * vsign(w_old);
      const T w_new = select(fr > T(0), w_old + (t + t_damp) * ii * h, w_old);
      store<T>(wp + i, w_new);
      store<T>(rp + i, load<T>(rp + i) + w_new * h);
      if constexpr (Energy) {
        const T w_mid = half * (w_old + w_new);
        const T inertia = select(ii > T(0), T(1) / select(ii > T(0), ii, T(1)), T(0));
        w_damp += select(fr > T(0), t_damp * w_mid * h, T(0));
        ke += half * inertia * w_mid * w_mid;
        if (atp) w_body += select(fr > T(0), load<T>(atp + i) * w_mid * h, T(0));
        if (itp) w_int += select(fr > T(0), load<T>(itp + i) * w_mid * h, T(0));
      }
    };
    spin_axis(s.wx, s.rot_x, s.tx, s.atx, s.itx);
    spin_axis(s.wy, s.rot_y, s.ty, s.aty, s.ity);
    spin_axis(s.wz, s.rot_z, s.tz, s.atz, s.itz);
  }
}

/// integrate() for one damping-frame variant (Radial: frame_dvr_dr != 0).
template <bool Rotation, bool Energy, class Path, class T, bool Radial>
inline IntegrateStats integrate_variant(BlockRange r, const IntegrateView& s, Real dt, Real alpha) noexcept {
  std::size_t i = r.begin;
  IntegrateStats out;
  // Lane blocks of kLanes (whatever the width of T) from r.begin, then a scalar tail: the energy
  // sums keep kLanes partial sums combined in one fixed tree, so they do not depend on the ISA.
  LaneSums<T> w_damp, ke, w_body, w_int;
  T max_d2(0);
  if constexpr (std::is_same_v<Path, SimdTag>) {
    constexpr std::size_t W = lanes_of<T>;
    for (; i + kLanes <= r.end; i += kLanes)
      for (std::size_t q = 0; q < LaneSums<T>::kParts; ++q)
        detail::integrate_lanes<Rotation, Energy, Radial>(i + q * W, s, dt, alpha, max_d2, w_damp.part[q], ke.part[q],
                                                          w_body.part[q], w_int.part[q]);
  }
  out.max_disp2 = lane_max(max_d2);
  out.work_damping = w_damp.sum(), out.kinetic = ke.sum(), out.work_body = w_body.sum(),
  out.work_internal = w_int.sum();
  Real max_d2_tail = 0, w_damp_tail = 0, ke_tail = 0, w_body_tail = 0, w_int_tail = 0;
  for (; i < r.end; ++i)
    detail::integrate_lanes<Rotation, Energy, Radial>(i, s, dt, alpha, max_d2_tail, w_damp_tail, ke_tail, w_body_tail,
                                                      w_int_tail);
  out.max_disp2 = vmax(out.max_disp2, max_d2_tail);
  out.work_damping += w_damp_tail;
  out.kinetic += ke_tail;
  out.work_body += w_body_tail;
  out.work_internal += w_int_tail;
  return out;
}
}  // namespace detail

/// Advances particles [r.begin, r.end) by one step: v += (F + F_damp)/m dt, x += v dt, and the same
/// for spin, with F_damp = -alpha |F| sign(v - v_ref) per component (v_ref: the damping frame,
/// IntegrateView::frame_*: an axial and a radial affine field, zero by default). Fixed components
/// keep their velocity.
template <bool Rotation, bool Energy, class Path = SimdTag, class T = RealBatch>
inline IntegrateStats integrate(BlockRange r, const IntegrateView& s, Real dt, Real alpha) noexcept {
  return s.frame_dvr_dr != 0 ? detail::integrate_variant<Rotation, Energy, Path, T, true>(r, s, dt, alpha)
                             : detail::integrate_variant<Rotation, Energy, Path, T, false>(r, s, dt, alpha);
}

}  // namespace dem::kernels
