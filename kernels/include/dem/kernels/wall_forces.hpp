// Ball-wall contacts for rigid walls (docs/model.md §4.2): infinite planes, platen discs, the inner
// surface of a rigid cylinder. The same ContactLaw as ball-ball, with the wall as body A.
#pragma once
#include <cstdint>
#include "dem/kernels/contact_models.hpp"
#include "dem/kernels/exec.hpp"

namespace dem::kernels {

enum class WallKind : std::uint8_t {
  plane,     ///< infinite plane through `point` with unit `normal` pointing to the ball side
  disc,      ///< disc face of radius `radius` centred at `point`, `normal` to the ball side; edge contacts too
  cylinder,  ///< inner surface of an infinite cylinder, axis through `point` along unit `normal`
  /// Outer surface of a cylinder of radius `radius` about the axis through `point` along `normal`,
  /// covering heights h in [0, length] along the axis (infinite if length <= 0): a platen skirt, or a
  /// rigid "sample" core for membrane tests. Balls outside it are pushed outward.
  cylinder_outer,
};

/// Geometry and motion of one rigid wall, SI. Plain data, copied into kernels.
struct WallGeom {
  WallKind kind = WallKind::plane;
  Real px = 0, py = 0, pz = 0;  // reference point [m]
  Real nx = 0, ny = 0, nz = 1;  // unit normal (plane, disc) or axis (cylinder)
  Real radius = 0;              // disc or cylinder radius [m]
  Real length = 0;              // axial extent of cylinder_outer [m] (<= 0: infinite)
  Real vx = 0, vy = 0, vz = 0;  // translational velocity [m/s]
  /// Disc only: balls of this particle group see the face as an infinite plane, so they cannot pass
  /// the face plane at any radius (a cap sealed to the membrane); -1: none. Other groups see the disc.
  std::int32_t plane_group = -1;
  /// Checkpoint fields (core/archive.hpp).
  template <class V> void fields(V& v) {
    v("kind:WallKind", kind), v("px", px), v("py", py), v("pz", pz), v("nx", nx), v("ny", ny), v("nz", nz);
    v("radius", radius), v("length", length), v("vx", vx), v("vy", vy), v("vz", vz), v("plane_group", plane_group);
  }
};

/// Signed gap geometry of a ball against a wall: returns the distance from the ball centre to the
/// closest wall point and the unit direction from that point to the centre (the contact normal,
/// pushing the ball away), for a ball of particle group `group`. Returns false if the wall has no
/// defined closest point (ball on the axis).
inline bool wall_closest(const WallGeom& w, int group, Real x, Real y, Real z, Real& dist, Real& nx, Real& ny,
                         Real& nz) noexcept {
  const Real rx = x - w.px, ry = y - w.py, rz = z - w.pz;
  const Real h = rx * w.nx + ry * w.ny + rz * w.nz;  // height along the normal / axis
  const WallKind kind = (w.kind == WallKind::disc && group == w.plane_group) ? WallKind::plane : w.kind;
  switch (kind) {
    case WallKind::plane:
      dist = h;
      nx = w.nx, ny = w.ny, nz = w.nz;
      return true;
    case WallKind::disc: {
      const Real qx = rx - h * w.nx, qy = ry - h * w.ny, qz = rz - h * w.nz;  // in-plane offset
      const Real q = std::sqrt(qx * qx + qy * qy + qz * qz);
      if (q <= w.radius) {
        dist = h;
        nx = w.nx, ny = w.ny, nz = w.nz;
        return true;
      }
      // Closest point on the rim circle.
      const Real s = w.radius / q;
      const Real ex = rx - s * qx, ey = ry - s * qy, ez = rz - s * qz;
      dist = std::sqrt(ex * ex + ey * ey + ez * ez);
      if (!(dist > 0)) return false;
      nx = ex / dist, ny = ey / dist, nz = ez / dist;
      return true;
    }
    case WallKind::cylinder: {
      const Real qx = rx - h * w.nx, qy = ry - h * w.ny, qz = rz - h * w.nz;
      const Real q = std::sqrt(qx * qx + qy * qy + qz * qz);
      if (!(q > 0)) return false;
      dist = w.radius - q;
      nx = -qx / q, ny = -qy / q, nz = -qz / q;  // inward: from the surface towards the axis
      return true;
    }
    case WallKind::cylinder_outer: {
      if (w.length > 0 && (h < 0 || h > w.length)) return false;
      const Real qx = rx - h * w.nx, qy = ry - h * w.ny, qz = rz - h * w.nz;
      const Real q = std::sqrt(qx * qx + qy * qy + qz * qz);
      if (!(q > 0)) return false;
      dist = q - w.radius;
      nx = qx / q, ny = qy / q, nz = qz / q;  // outward: from the surface away from the axis
      return true;
    }
  }
  return false;
}

/// Ball-wall contact list (CSR by particle, built at neighbour rebuilds) with history and outputs.
struct WallContactView {
  std::size_t n_entries = 0;
  const Index* p;                              // particle index
  const Index* w;                              // wall index
  ConstantColumns constants;                   // the law's per-contact constants (set at rebuild)
  Real *fs_x, *fs_y, *fs_z, *n_x, *n_y, *n_z;  // history (force on the ball)
  Real *f_x, *f_y, *f_z;                       // output: force on the ball [N]
  Real *t_x, *t_y, *t_z;                       // output: moment on the ball [N m]
  Real* overlap;                               // output [m]
  Real *e_elastic, *e_slip, *e_visc;           // energy outputs (only if Energy; e_visc if viscous or rolling)
  const std::uint8_t* group = nullptr;         // particle groups (for WallGeom::plane_group)
  Real *mr_x = nullptr, *mr_y = nullptr, *mr_z = nullptr;  // history: rolling spring torque on the ball (rolling)
};

/// Computes entries [r.begin, r.end) with contact law `Law`, the wall as body A (no spin, zero
/// curvature). Scalar: wall contacts are few and branchy.
template <class Law, class Features> inline void compute_wall_forces(BlockRange r, const BodyView& b,
                                                                     const WallGeom* walls, const WallContactView& q,
                                                                     Real dt, bool no_tension = false) noexcept {
  static_assert(Features::has_rotation || !Law::has_rolling, "rolling resistance needs rotation");
  for (std::size_t c = r.begin; c < r.end; ++c) {
    const Index i = q.p[c];
    const WallGeom& w = walls[q.w[c]];
    Real dist = 0;
    Vec3<Real> n{0, 0, 0};
    const bool has = wall_closest(w, q.group ? int(q.group[i]) : -1, b.x[i], b.y[i], b.z[i], dist, n.x, n.y, n.z);
    const Real u_n = has ? b.r[i] - dist : Real(-1);
    const bool active = has && u_n >= 0;
    q.overlap[c] = u_n;
    if (!active) {
      q.fs_x[c] = q.fs_y[c] = q.fs_z[c] = 0;
      q.n_x[c] = q.n_y[c] = q.n_z[c] = 0;
      q.f_x[c] = q.f_y[c] = q.f_z[c] = 0;
      if constexpr (Features::has_rotation) q.t_x[c] = q.t_y[c] = q.t_z[c] = 0;
      if constexpr (Law::has_rolling) q.mr_x[c] = q.mr_y[c] = q.mr_z[c] = 0;
      if constexpr (Features::has_energy) {
        q.e_elastic[c] = q.e_slip[c] = 0;
        if constexpr (Features::has_viscous || Law::has_rolling) q.e_visc[c] = 0;
      }
      continue;
    }
    const Real l = b.r[i] - 0.5 * u_n;  // x_c - x_ball = -l n
    Vec3<Real> v{b.vx[i] - w.vx, b.vy[i] - w.vy, b.vz[i] - w.vz};
    Real phi = 0;
    Vec3<Real> w_r{0, 0, 0};  // rolling part of the ball's spin (the wall does not spin)
    if constexpr (Features::has_rotation) {
      const Vec3<Real> om{b.wx[i], b.wy[i], b.wz[i]};
      v = v - l * cross(om, n);  // omega x (-l n)
      phi = 0.5 * dot(om, n) * dt;
      if constexpr (Law::has_rolling) {
        const Real w_n = dot(om, n);
        w_r = Vec3<Real>{om.x - w_n * n.x, om.y - w_n * n.y, om.z - w_n * n.z};
      }
    }
    const Real v_n = dot(v, n);
    const Vec3<Real> v_s{v.x - v_n * n.x, v.y - v_n * n.y, v.z - v_n * n.z};
    Vec3<Real> fs{q.fs_x[c], q.fs_y[c], q.fs_z[c]};
    const Vec3<Real> n_old{q.n_x[c], q.n_y[c], q.n_z[c]};
    Vec3<Real> m_k{0, 0, 0};
    if constexpr (Law::has_rolling) {
      Real s_phi = 0, c_phi = 1;
      vsincos(phi, s_phi, c_phi);
      rotate_shear(fs, n_old, n, s_phi, c_phi);
      m_k = Vec3<Real>{q.mr_x[c], q.mr_y[c], q.mr_z[c]};
      rotate_shear(m_k, n_old, n, s_phi, c_phi);
    } else {
      rotate_shear(fs, n_old, n, phi);
    }
    const auto k = Law::template load<Real>(q.constants, c);  // at first use (fewer spills)
    const ContactForce<Real> cf =
        contact_force<typename Law::model_type, Features::has_viscous>(k.model, u_n, v_n, v_s, fs, dt, no_tension);
    q.fs_x[c] = fs.x, q.fs_y[c] = fs.y, q.fs_z[c] = fs.z;
    q.n_x[c] = n.x, q.n_y[c] = n.y, q.n_z[c] = n.z;
    const Vec3<Real> ft = fs + cf.f_visc;
    q.f_x[c] = cf.f_n * n.x + ft.x;
    q.f_y[c] = cf.f_n * n.y + ft.y;
    q.f_z[c] = cf.f_n * n.z + ft.z;
    [[maybe_unused]] Real e_roll_el = 0, e_roll_slip = 0, e_roll_visc = 0;
    if constexpr (Features::has_rotation) {
      const Vec3<Real> nxf = cross(n, ft);
      if constexpr (Law::has_rolling) {
        const auto rt = Law::rolling_type::torque(k.rolling, cf.spring.k_t, cf.spring.f_n, w_r, m_k, dt);
        q.mr_x[c] = m_k.x, q.mr_y[c] = m_k.y, q.mr_z[c] = m_k.z;
        q.t_x[c] = -l * nxf.x + rt.m.x, q.t_y[c] = -l * nxf.y + rt.m.y, q.t_z[c] = -l * nxf.z + rt.m.z;
        e_roll_el = rt.e_elastic, e_roll_slip = rt.e_slip, e_roll_visc = rt.e_visc;
      } else {
        q.t_x[c] = -l * nxf.x, q.t_y[c] = -l * nxf.y, q.t_z[c] = -l * nxf.z;
      }
    }
    if constexpr (Features::has_energy) {
      q.e_elastic[c] = Law::model_type::elastic_energy(k.model, cf.spring, u_n, fs);
      q.e_slip[c] = cf.e_slip;
      if constexpr (Features::has_viscous) q.e_visc[c] = cf.e_visc;
      if constexpr (Law::has_rolling) {
        q.e_elastic[c] += e_roll_el, q.e_slip[c] += e_roll_slip;
        q.e_visc[c] = (Features::has_viscous ? q.e_visc[c] : Real(0)) + e_roll_visc;
      }
    }
  }
}

}  // namespace dem::kernels
