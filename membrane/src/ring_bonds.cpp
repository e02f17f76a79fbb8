// The ring-array contact-bond kernel of the membrane (see ring_bonds.hpp for the layout).
#include "dem/membrane/ring_bonds.hpp"
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include "dem/kernels/bond_forces.hpp"
#include "dem/kernels/contact_models.hpp"
#include "dem/kernels/exec.hpp"
#include "dem/kernels/simd.hpp"

namespace dem::membrane {

namespace k = dem::kernels;
using core::InvalidInput;
using k::BreakMode;
using k::RealBatch;
using k::Vec3;

namespace {

struct Body {
  const Real *x, *y, *z, *vx, *vy, *vz, *wx, *wy, *wz;
  const Real* r;     // bond radii, 0-based in the block: r[i - base] for store index i
  std::size_t base;  // the block's first store index
  Real dz0_sq;       // the latex bonds' rest spacing above the current row, squared (interrow_dz[row]^2)
};
/// Slot state (global, index k = slot * n_balls + ball).
struct StateView {
  Real *fs_x, *fs_y, *fs_z;
  Real *on_x, *on_y, *on_z;  // output normals (keep_overlap), else null
  const std::uint8_t* intact;
  std::uint8_t* mode;
};
/// Slot outputs F (force on B), n x F_s and U_n, at index slot * stride + local (a block's scratch
/// or an edge buffer).
struct OutView {
  Real *f_x, *f_y, *f_z, *m_x, *m_y, *m_z, *un;
  std::size_t stride;
  std::size_t at(std::size_t slot, std::size_t local) const noexcept { return slot * stride + local; }
};
OutView out_view(Real* base, std::size_t stride) noexcept {
  const std::size_t c = RingBonds::kSlots * stride;
  return {base, base + c, base + 2 * c, base + 3 * c, base + 4 * c, base + 5 * c, base + 6 * c, stride};
}
constexpr std::size_t kOutComponents = 7;
struct Consts {
  Real k_n, k_s, mu, dt, strength_n, strength_s;
  Real k_t;          // normal stiffness in tension (the Tension variant; = k_n otherwise)
  Real shear_safe2;  // f2 below this proves |F_s| < strength_s without the square root
  Real cut;          // inter-row bonds in compression: stiffness scale (the Cut variant)
  Real cut_shear;    // ... and the factor on the stored shear force per step (= cut, or 1: elastic shear)
  Real cut_ks;       // ... and their shear stiffness / k_s (interrow_shear_ratio with elastic shear, else 1)
};

using k::any_lane;
inline bool any_of(bool m) noexcept { return m; }
template <class M> inline bool any_of(const M& m) noexcept { return any_lane(m); }

/// Marks the lanes of `fail` (a failing breakage test) in mode[k + lane]: tension where `ten`, else shear.
template <class T, class M>
inline void mark_failures(std::size_t k, const M& ten, const M& fail, std::uint8_t* mode) noexcept {
  if constexpr (k::is_batch<T>::value) {
    alignas(64) Real t[T::size], f[T::size];
    k::select(ten, T(1), T(0)).store_aligned(t);
    k::select(fail, T(1), T(0)).store_aligned(f);
    for (std::size_t l = 0; l < T::size; ++l)
      if (f[l] != 0) mode[k + l] = static_cast<std::uint8_t>(t[l] != 0 ? BreakMode::tension : BreakMode::shear);
  } else {
    mode[k] = static_cast<std::uint8_t>(ten ? BreakMode::tension : BreakMode::shear);
  }
}

/// Intact contact bonds, lanes [kk, kk + lanes) of the slot state and [lo, lo + lanes) of the outputs:
/// A at store indices [i, i + lanes), B at [j, j + lanes) (contiguous for a batch; any j for a
/// scalar). The arithmetic of kernels::detail::intact_contact_bond_lanes (and of the scalar
/// intact-contact branch), with the breakage test of check_bond_breakage. Returns true if a lane
/// failed (its mode is set).
/// The pair geometry of a lane block: normal, U_n, tangential relative velocity, twist angle.
/// n_old: the normal at the previous step's positions, x - v dt (the velocities at the force
/// evaluation are the v(t - dt/2) that moved every ball, fixed or free, from x(t - dt) to x(t)), so
/// it equals the normal the previous step computed up to round-off, without storing it: 0.9 MB less
/// read and 0.9 MB less written per step on the reference membrane.
template <class T> struct BondGeom {
  Vec3<T> n, n_old, v_s;
  T u_n, phi;
};
/// Geometry scratch of one row and slot: n, n_old, v_s, U_n, phi per column.
struct GeomRow {
  Real *n_x, *n_y, *n_z, *no_x, *no_y, *no_z, *vs_x, *vs_y, *vs_z, *un, *phi;
};
constexpr std::size_t kGeomComponents = 11;
/// (FirstOrder: n_old is not needed, neither stored nor loaded.)
template <bool FirstOrder, class T>
[[gnu::always_inline]] inline void store_geom(const GeomRow& g, std::size_t q, const BondGeom<T>& v) noexcept {
  k::store<T>(g.n_x + q, v.n.x), k::store<T>(g.n_y + q, v.n.y), k::store<T>(g.n_z + q, v.n.z);
  if constexpr (!FirstOrder)
    k::store<T>(g.no_x + q, v.n_old.x), k::store<T>(g.no_y + q, v.n_old.y), k::store<T>(g.no_z + q, v.n_old.z);
  k::store<T>(g.vs_x + q, v.v_s.x), k::store<T>(g.vs_y + q, v.v_s.y), k::store<T>(g.vs_z + q, v.v_s.z);
  k::store<T>(g.un + q, v.u_n), k::store<T>(g.phi + q, v.phi);
}
template <bool FirstOrder, class T>
[[gnu::always_inline]] inline BondGeom<T> load_geom(const GeomRow& g, std::size_t q) noexcept {
  using k::load;
  Vec3<T> n_old{T(0), T(0), T(0)};
  if constexpr (!FirstOrder) n_old = Vec3<T>{load<T>(g.no_x + q), load<T>(g.no_y + q), load<T>(g.no_z + q)};
  return {{load<T>(g.n_x + q), load<T>(g.n_y + q), load<T>(g.n_z + q)},
          n_old,
          {load<T>(g.vs_x + q), load<T>(g.vs_y + q), load<T>(g.vs_z + q)},
          load<T>(g.un + q),
          load<T>(g.phi + q)};
}

/// The first-order shear rotation (RingBonds::ShearRotation::first_order): F_s is carried into the
/// new tangent plane by projection, F_s - (F_s . n) n, and turned about n by the twist phi to first
/// order, + phi n x F_s. For a per-step turn a of the normal this is the exact rotation up to
/// O(a^2) |F_s|: the magnitude shrinks by cos a per step (no restoring factor), a relative
/// 1 - prod cos a_i ~ sum a_i^2 / 2 over a run (1.2e-6 for a 90 deg turn in 1e6 steps), and a twist
/// adds |F_s| phi^2 / 2 per step. No n_old, no square root, no sincos: ~15 vector operations per
/// lane block instead of ~95 (rotate_shear's ~72 and n_old's ~22 in geom_lanes).
template <bool Rotation, class T>
[[gnu::always_inline]] inline void rotate_shear_first_order(Vec3<T>& fs, const Vec3<T>& n, const T& phi) noexcept {
  const T fn = k::dot(fs, n);
  Vec3<T> p{fs.x - fn * n.x, fs.y - fn * n.y, fs.z - fn * n.z};
  if constexpr (Rotation) {
    const Vec3<T> nxp = k::cross(n, p);
    p = Vec3<T>{p.x + phi * nxp.x, p.y + phi * nxp.y, p.z + phi * nxp.z};
  }
  fs = p;
}

/// Geometry of lanes: A at store indices [i, i + lanes), B at [j, j + lanes) (contiguous for a
/// batch; any j for a scalar).
template <bool Rotation, bool FirstOrder, class T, bool Latex = false>
[[gnu::always_inline]] inline BondGeom<T> geom_lanes(std::size_t i, std::size_t j, const Body& b, Real dt) noexcept {
  using k::load;
  const Vec3<T> dx{load<T>(b.x + j) - load<T>(b.x + i), load<T>(b.y + j) - load<T>(b.y + i),
                   load<T>(b.z + j) - load<T>(b.z + i)};
  const T ri = load<T>(b.r + (i - b.base)), rj = load<T>(b.r + (j - b.base));
  const T d = k::vsqrt(k::dot(dx, dx));
  const auto has_d = d > T(0);
  const T inv_d = k::select(has_d, T(1) / k::select(has_d, d, T(1)), T(0));
  const Vec3<T> n{dx.x * inv_d, dx.y * inv_d, dx.z * inv_d};
  // A latex bond between rows (D14) is at rest when the rows are dz0 apart whatever the ring's radius:
  // rest length sqrt(c^2 + dz0^2), c^2 = h^2 - (r_B - r_A)^2 the balls' horizontal separation along the
  // ring (h the whole horizontal separation, r the distance from the sample axis), so a bulge or a
  // contraction of both rows does not load it, while a ball sinking radially out of its neighbours'
  // surface (into a surface void of the sample) stretches it. Else the rest length r_A + r_B.
  // (~8 flops and 2 square roots more per bond.)
  T u_n;
  if constexpr (Latex) {
    const T xi = load<T>(b.x + i), yi = load<T>(b.y + i), xj = load<T>(b.x + j), yj = load<T>(b.y + j);
    const T dr = k::vsqrt(xj * xj + yj * yj) - k::vsqrt(xi * xi + yi * yi);
    const T c2 = k::vmax(T(0), dx.x * dx.x + dx.y * dx.y - dr * dr);
    u_n = k::vsqrt(c2 + T(b.dz0_sq)) - d;
  } else {
    u_n = ri + rj - d;
  }
  Vec3<T> v{load<T>(b.vx + j) - load<T>(b.vx + i), load<T>(b.vy + j) - load<T>(b.vy + i),
            load<T>(b.vz + j) - load<T>(b.vz + i)};
  Vec3<T> n_old{T(0), T(0), T(0)};
  if constexpr (!FirstOrder) {  // (the first-order rotation needs no n_old)
    const T h(dt);
    const Vec3<T> dxo{dx.x - h * v.x, dx.y - h * v.y, dx.z - h * v.z};  // x_j - x_i at the previous step
    // |dxo|^2 = d^2 (1 - eps), eps = dt (2 dx.v - dt |v|^2) / d^2, ~1e-6 per step (relative speeds of
    // mm/s, dt ~ 1e-6 s, d ~ 1 mm): 1/|dxo| = inv_d (1 + eps/2 + 3 eps^2/8 + 5 eps^3/16), exact to double
    // precision below |eps| = 1e-5 (the next term is < 3e-21); that saves a square root and a division.
    const T eps = h * (T(2) * k::dot(dx, v) - h * k::dot(v, v)) * inv_d * inv_d;
    // (Each lane by its own eps: a slot's result does not depend on its lane neighbours.)
    const auto small = k::vabs(eps) < T(1e-5);
    T inv_o = inv_d * (T(1) + eps * (T(0.5) + eps * (T(0.375) + eps * T(0.3125))));
    if (!k::all_lanes(small)) [[unlikely]] {
      const T d_o = k::vsqrt(k::dot(dxo, dxo));
      const auto has_o = d_o > T(0);
      inv_o = k::select(small, inv_o, k::select(has_o, T(1) / k::select(has_o, d_o, T(1)), T(0)));
    }
    n_old = Vec3<T>{dxo.x * inv_o, dxo.y * inv_o, dxo.z * inv_o};
  }
  T phi(0);
  if constexpr (Rotation) {
    const T l_i = ri - T(0.5) * u_n, l_j = rj - T(0.5) * u_n;
    const Vec3<T> wi{load<T>(b.wx + i), load<T>(b.wy + i), load<T>(b.wz + i)};
    const Vec3<T> wj{load<T>(b.wx + j), load<T>(b.wy + j), load<T>(b.wz + j)};
    const Vec3<T> w_sum{l_i * wi.x + l_j * wj.x, l_i * wi.y + l_j * wj.y, l_i * wi.z + l_j * wj.z};
    v = v - k::cross(w_sum, n);
    phi = T(0.5) * k::dot(wi + wj, n) * T(dt);
  }
  const T v_n = k::dot(v, n);
  return {n, n_old, Vec3<T>{v.x - v_n * n.x, v.y - v_n * n.y, v.z - v_n * n.z}, u_n, phi};
}

/// Intact contact bonds from their geometry, lanes [kk, kk + lanes) of the slot state and
/// [lo, lo + lanes) of the outputs. Together with geom_lanes the arithmetic of
/// kernels::detail::intact_contact_bond_lanes (and of the scalar intact-contact branch), with the
/// breakage test of check_bond_breakage. Returns true if a lane failed (its mode is set). (Two
/// functions: for the exact rotation a row's geometry first, then its forces, keeps each loop short
/// enough for the out-of-order window to overlap consecutive lane blocks; the shorter first-order
/// body runs both in one loop, which saves the geometry scratch's stores and loads.)
template <bool Rotation, bool Energy, bool Tension, bool FirstOrder, bool SlotCut, class T>
[[gnu::always_inline]] inline bool force_lanes(const BondGeom<T>& g, std::size_t kk, std::size_t lo, const StateView& s,
                                               const OutView& o, const Consts& c, T& e_el) noexcept {
  using k::load;
  using k::store;
  const Vec3<T>& n = g.n;
  const Vec3<T>& v_s = g.v_s;
  const T u_n = g.u_n;
  store<T>(o.un + lo, u_n);
  Vec3<T> fs{load<T>(s.fs_x + kk), load<T>(s.fs_y + kk), load<T>(s.fs_z + kk)};
  if constexpr (FirstOrder) rotate_shear_first_order<Rotation>(fs, n, g.phi);
  else k::rotate_shear(fs, g.n_old, n, g.phi);
  T kdt = T(c.k_s) * T(c.dt);
  // (a compressed bond between rows: its own shear stiffness, cut_ks x k_s; cut_ks = 1 gives k_s exactly)
  if constexpr (SlotCut) kdt = k::select(u_n > T(0), T(c.cut_ks) * kdt, kdt);
  fs = Vec3<T>{fs.x - kdt * v_s.x, fs.y - kdt * v_s.y, fs.z - kdt * v_s.z};
  // Normal force K_n U_n; the Tension variant (membrane.tension_ratio < 1, the paper's Fig. 4b
  // model) has a softer spring K_t while the bond is stretched (U_n < 0).
  T k_eff(c.k_n);
  if constexpr (Tension) k_eff = k::select(u_n < T(0), T(c.k_t), T(c.k_n));
  if constexpr (SlotCut) {  // a bond between rows in compression (D14): cut x the stiffness, shear scaled
    // (interrow_shear_elastic: the shear spring stays elastic, cut_shear = 1)
    const auto comp = u_n > T(0);
    k_eff = k::select(comp, T(c.cut) * T(c.k_n), k_eff);
    const T sc = k::select(comp, T(c.cut_shear), T(1));
    fs = Vec3<T>{sc * fs.x, sc * fs.y, sc * fs.z};
  }
  const T fn = k_eff * u_n;
  store<T>(s.fs_x + kk, fs.x), store<T>(s.fs_y + kk, fs.y), store<T>(s.fs_z + kk, fs.z);
  if (s.on_x) store<T>(s.on_x + kk, n.x), store<T>(s.on_y + kk, n.y), store<T>(s.on_z + kk, n.z);
  store<T>(o.f_x + lo, fn * n.x + fs.x), store<T>(o.f_y + lo, fn * n.y + fs.y), store<T>(o.f_z + lo, fn * n.z + fs.z);
  if constexpr (Rotation) {
    const Vec3<T> nxf = k::cross(n, fs);
    store<T>(o.m_x + lo, nxf.x), store<T>(o.m_y + lo, nxf.y), store<T>(o.m_z + lo, nxf.z);
  }
  const T f2 = k::dot(fs, fs);
  if constexpr (Energy) {
    T e(0);
    if (c.k_n > 0) e = T(0.5) * fn * fn / k::select(k_eff > T(0), k_eff, T(1));
    if (c.k_s > 0) {
      T ks(c.k_s);
      if constexpr (SlotCut) ks = k::select(u_n > T(0), T(c.cut_ks) * ks, ks);
      e = e + T(0.5) * f2 / ks;
    }
    e_el += e;
  }
  // Breakage (check_bond_breakage): tension if -F_n >= F_n^c, else shear if |F_s| >= F_s^c.
  const auto ten = -fn >= T(c.strength_n);
  auto fail = ten;
  if (any_of(!(f2 < T(c.shear_safe2)))) [[unlikely]]  // some lane near or above the shear strength
    fail = fail || k::vsqrt(f2) >= T(c.strength_s);
  if (!any_of(fail)) [[likely]]
    return false;
  mark_failures<T>(kk, ten, fail, s.mode);
  return true;
}

/// geom_lanes + force_lanes (the scalar path).
template <bool Rotation, bool Energy, bool Tension, bool FirstOrder, bool SlotCut, class T>
[[gnu::always_inline]] inline bool intact_lanes(std::size_t i, std::size_t j, std::size_t kk, std::size_t lo,
                                                const Body& b, const StateView& s, const OutView& o, const Consts& c,
                                                T& e_el) noexcept {
  return force_lanes<Rotation, Energy, Tension, FirstOrder, SlotCut, T>(
      geom_lanes<Rotation, FirstOrder, T, SlotCut>(i, j, b, c.dt), kk, lo, s, o, c, e_el);
}

/// One broken contact bond (a frictional contact, compression only): the contact branch of
/// kernels::compute_bond_forces for is_intact == 0.
template <bool Rotation, bool Energy, bool FirstOrder>
inline void broken_bond(std::size_t i, std::size_t j, std::size_t kk, std::size_t lo, const Body& b, const StateView& s,
                        const OutView& o, const Consts& c, Real& e_el, Real& e_slip) noexcept {
  using V3 = Vec3<Real>;
  const V3 dx{b.x[j] - b.x[i], b.y[j] - b.y[i], b.z[j] - b.z[i]};
  const Real d = std::sqrt(k::dot(dx, dx));
  const Real inv_d = d > 0 ? 1 / d : Real(0);
  const V3 n{dx.x * inv_d, dx.y * inv_d, dx.z * inv_d};
  const Real ri = b.r[i - b.base], rj = b.r[j - b.base];
  const Real u_n = ri + rj - d;
  o.un[lo] = u_n;
  V3 v{b.vx[j] - b.vx[i], b.vy[j] - b.vy[i], b.vz[j] - b.vz[i]};
  const V3 dxo{dx.x - c.dt * v.x, dx.y - c.dt * v.y, dx.z - c.dt * v.z};  // as geom_lanes
  const Real d_o = std::sqrt(k::dot(dxo, dxo));
  const Real inv_o = d_o > 0 ? 1 / d_o : Real(0);
  const V3 n_old{dxo.x * inv_o, dxo.y * inv_o, dxo.z * inv_o};
  Real phi = 0;
  if constexpr (Rotation) {
    const Real l_i = ri - 0.5 * u_n, l_j = rj - 0.5 * u_n;
    const V3 wi{b.wx[i], b.wy[i], b.wz[i]}, wj{b.wx[j], b.wy[j], b.wz[j]};
    const V3 w_sum{l_i * wi.x + l_j * wj.x, l_i * wi.y + l_j * wj.y, l_i * wi.z + l_j * wj.z};
    v = v - k::cross(w_sum, n);
    phi = 0.5 * k::dot(wi + wj, n) * c.dt;
  }
  const Real v_n = k::dot(v, n);
  const V3 v_s{v.x - v_n * n.x, v.y - v_n * n.y, v.z - v_n * n.z};
  V3 fs{s.fs_x[kk], s.fs_y[kk], s.fs_z[kk]};
  const bool active = u_n >= 0;
  if constexpr (FirstOrder) rotate_shear_first_order<Rotation>(fs, n, phi);
  else k::rotate_shear(fs, n_old, n, phi);  // an open contact had F_s = 0: nothing to rotate
  // The linear contact law (kernels::LinearSpring, as in the pair kernel) with the bond's springs.
  const k::LinearSpring::Constants<Real> law{c.k_n, c.k_s, c.mu, 0, 0};
  const k::ContactForce<Real> cf = k::contact_force<k::LinearSpring, false>(law, u_n, v_n, v_s, fs, c.dt, false);
  Real fn = cf.f_n, slip = cf.e_slip;
  if (!active) fs = V3{0, 0, 0}, fn = 0, slip = 0;
  s.fs_x[kk] = fs.x, s.fs_y[kk] = fs.y, s.fs_z[kk] = fs.z;
  if (s.on_x) s.on_x[kk] = n.x, s.on_y[kk] = n.y, s.on_z[kk] = n.z;
  o.f_x[lo] = fn * n.x + fs.x, o.f_y[lo] = fn * n.y + fs.y, o.f_z[lo] = fn * n.z + fs.z;
  if constexpr (Rotation) {
    const V3 nxf = k::cross(n, fs);
    o.m_x[lo] = nxf.x, o.m_y[lo] = nxf.y, o.m_z[lo] = nxf.z;
  }
  if constexpr (Energy) {
    if (active) e_el += k::LinearSpring::elastic_energy(law, k::Springs<Real>{fn, c.k_s}, u_n, fs);
    e_slip += slip;
  }
}

/// Per-ball resultant of a lane block (output indices in GatherIdx): as B of the down-neighbours'
/// up_b slot (db) and up_a slot (da), as B of the west neighbour's east slot (w), as A of the own
/// east, up_a and up_b slots; in that order.
template <class T> struct Resultant { Vec3<T> f{T(0), T(0), T(0)}, t{T(0), T(0), T(0)}; };
struct GatherIdx {
  std::size_t b_lo, w_lo, db_lo, da_lo;  // output indices (own view: ball, west; down view: db, da)
};
/// Adds one slot's force and lever moment to `out`: as B (+F, -l_B n x F_s) or as A (-F, -l_A n x F_s).
template <bool Rotation, bool AsB, class T>
[[gnu::always_inline]] inline void add_slot(Resultant<T>& out, const OutView& o, std::size_t q, const T& rb) noexcept {
  using k::load;
  const Vec3<T> f{load<T>(o.f_x + q), load<T>(o.f_y + q), load<T>(o.f_z + q)};
  if constexpr (AsB) out.f = out.f + f;
  else out.f = out.f - f;
  if constexpr (Rotation) {
    const T l = rb - T(0.5) * load<T>(o.un + q);
    out.t.x += -l * load<T>(o.m_x + q);
    out.t.y += -l * load<T>(o.m_y + q);
    out.t.z += -l * load<T>(o.m_z + q);
  }
}
template <bool Rotation, class T>
[[gnu::always_inline]] inline Resultant<T> gather_lanes(const Real* r_b, const GatherIdx& g, const OutView& own,
                                                        const OutView& down, bool has_down, bool has_up) noexcept {
  Resultant<T> out;
  T rb(0);
  if constexpr (Rotation) rb = k::load<T>(r_b);
  constexpr std::size_t E = RingBonds::east, A = RingBonds::up_a, B = RingBonds::up_b;
  if (has_down) {
    add_slot<Rotation, true>(out, down, down.at(B, g.db_lo), rb);
    add_slot<Rotation, true>(out, down, down.at(A, g.da_lo), rb);
  }
  add_slot<Rotation, true>(out, own, own.at(E, g.w_lo), rb);
  add_slot<Rotation, false>(out, own, own.at(E, g.b_lo), rb);
  if (has_up) {
    add_slot<Rotation, false>(out, own, own.at(A, g.b_lo), rb);
    add_slot<Rotation, false>(out, own, own.at(B, g.b_lo), rb);
  }
  return out;
}

struct Applied {
  Real *ax, *ay, *az, *atx, *aty, *atz;
  Real *rfx, *rfy, *rfz, *rtx, *rty, *rtz;  // ball-indexed resultants (track_energy), else null
};

/// Writes one lane block's resultants into the applied arrays (add or assign) and, with Energy, the
/// ball-indexed resultants.
/// Row base forces (RingApply::row_force), column-indexed, or null.
struct RowBase {
  const Real *fx = nullptr, *fy = nullptr, *fz = nullptr;
};
template <bool Rotation, bool Energy, class T>
[[gnu::always_inline]] inline void write_resultant(const Applied& ap, std::size_t begin, std::size_t b,
                                                   const Resultant<T>& res, RingApply apply, const RowBase& base,
                                                   std::size_t col) noexcept {
  using k::load;
  using k::store;
  const std::size_t i = begin + b;
  const bool add_f = apply.add_forces, add_t = apply.add_moments;
  if (base.fx) {  // base + resultant (the same sum as assigning the base first, then adding)
    store<T>(ap.ax + i, load<T>(base.fx + col) + res.f.x);
    store<T>(ap.ay + i, load<T>(base.fy + col) + res.f.y);
    store<T>(ap.az + i, load<T>(base.fz + col) + res.f.z);
  } else {
    store<T>(ap.ax + i, add_f ? load<T>(ap.ax + i) + res.f.x : res.f.x);
    store<T>(ap.ay + i, add_f ? load<T>(ap.ay + i) + res.f.y : res.f.y);
    store<T>(ap.az + i, add_f ? load<T>(ap.az + i) + res.f.z : res.f.z);
  }
  if (Rotation || !add_t) {
    store<T>(ap.atx + i, add_t ? load<T>(ap.atx + i) + res.t.x : res.t.x);
    store<T>(ap.aty + i, add_t ? load<T>(ap.aty + i) + res.t.y : res.t.y);
    store<T>(ap.atz + i, add_t ? load<T>(ap.atz + i) + res.t.z : res.t.z);
  }
  if constexpr (Energy) {
    store<T>(ap.rfx + b, res.f.x), store<T>(ap.rfy + b, res.f.y), store<T>(ap.rfz + b, res.f.z);
    store<T>(ap.rtx + b, res.t.x), store<T>(ap.rty + b, res.t.y), store<T>(ap.rtz + b, res.t.z);
  }
}

/// The resultants of one row: ball b = row * cols + c gathers from `own` (its row at own_lo + c) and
/// `down` (the row below at down_lo + c). `radius`: the bond radii, 0-based in the block.
template <bool Rotation, bool Energy>
void gather_row(std::size_t row, const RingGrid& grid, std::size_t begin, const Real* radius, const OutView& own,
                std::size_t own_lo, const OutView& down, std::size_t down_lo, const Applied& ap, RingApply apply) {
  const std::size_t cols = grid.cols;
  const bool has_down = row > 0, has_up = row + 1 < grid.rows;
  const bool down_even = has_down && (row - 1) % 2 == 0;
  const std::size_t o = row * cols;
  RowBase base;
  if (apply.row_force) {
    thread_local std::vector<Real> buf;
    if (buf.size() < 3 * cols) buf.resize(3 * cols);
    apply.row_force(apply.row_force_user, row, buf.data(), buf.data() + cols, buf.data() + 2 * cols);
    base = {buf.data(), buf.data() + cols, buf.data() + 2 * cols};
  }
  auto write = [&](std::size_t b, const auto& res)
                   [[gnu::always_inline]] { write_resultant<Rotation, Energy>(ap, begin, b, res, apply, base, b - o); };
  // Down-neighbour columns of column c: (even row below) up_b of c, up_a of c + 1; (odd) up_b of
  // c - 1, up_a of c.
  auto scalar = [&](std::size_t c) {
    const std::size_t wc = c == 0 ? cols - 1 : c - 1;
    std::size_t dbc = 0, dac = 0;
    if (has_down) {
      if (down_even) dbc = c, dac = c + 1 == cols ? 0 : c + 1;
      else dbc = c == 0 ? cols - 1 : c - 1, dac = c;
    }
    const GatherIdx g{own_lo + c, own_lo + wc, down_lo + dbc, down_lo + dac};
    write(o + c, gather_lanes<Rotation, Real>(radius + o + c, g, own, down, has_down, has_up));
  };
  // Columns [1, hi): all neighbours at constant offsets.
  const std::size_t hi = down_even ? cols - 1 : cols;
  const std::ptrdiff_t db_off = down_even ? 0 : -1, da_off = down_even ? 1 : 0;
  scalar(0);
  std::size_t c = 1;
  for (; c + k::kBatch <= hi; c += k::kBatch) {
    const GatherIdx g{own_lo + c, own_lo + c - 1,
                      down_lo + static_cast<std::size_t>(static_cast<std::ptrdiff_t>(c) + db_off),
                      down_lo + static_cast<std::size_t>(static_cast<std::ptrdiff_t>(c) + da_off)};
    write(o + c, gather_lanes<Rotation, RealBatch>(radius + o + c, g, own, down, has_down, has_up));
  }
  for (; c < cols; ++c) scalar(c);
}

void require(bool ok, const std::string& msg) {
  if (!ok) throw InvalidInput("ring bonds: " + msg);
}

}  // namespace

std::size_t RingBonds::partner(std::size_t ball, std::size_t slot) const noexcept {
  const std::size_t row = ball / grid_.cols, col = ball % grid_.cols;
  if (slot == east) return grid_.index(row, static_cast<std::ptrdiff_t>(col) + 1);
  std::size_t a = 0, b = 0;
  grid_.up_neighbours(row, col, a, b);
  return slot == up_a ? a : b;
}

k::Vec3<Real> RingBonds::force(std::size_t ball, std::size_t slot) const noexcept {
  const std::size_t kk = slot_index(ball, slot);
  if (overlap.size() <= kk) return {0, 0, 0};  // keep_overlap was off
  Real k = overlap[kk] < 0 && is_intact[kk] ? k_t_ : k_n_;
  // a compressed latex bond between rows: its own stiffness, as in the kernel and axial_force_profile
  if (latex_interrow && slot != east && overlap[kk] > 0 && is_intact[kk]) k = interrow_compression_ratio * k_n_;
  const Real fn = k * overlap[kk];
  if (!is_intact[kk] && overlap[kk] < 0) return {0, 0, 0};
  return {fn * n_x[kk] + fs_x[kk], fn * n_y[kk] + fs_y[kk], fn * n_z[kk] + fs_z[kk]};  // n_x: with keep_overlap
}

k::Vec3<Real> RingBonds::lever_moment(std::size_t ball, std::size_t slot) const noexcept {
  const std::size_t kk = slot_index(ball, slot);
  if (n_x.size() <= kk) return {0, 0, 0};  // keep_overlap was off
  return k::cross(k::Vec3<Real>{n_x[kk], n_y[kk], n_z[kk]}, k::Vec3<Real>{fs_x[kk], fs_y[kk], fs_z[kk]});
}

void RingBonds::init(const core::Simulation& sim, std::size_t begin, const RingGrid& grid, Real strength_n,
                     Real strength_s, Real tension_ratio) {
  const auto& ps = sim.particles();
  require(grid.rows >= 1 && grid.cols >= 3, "the ring array needs >= 1 row of >= 3 balls");
  require(begin + grid.size() <= ps.size(), "block out of range");
  require(strength_n >= 0 && strength_s >= 0, "strengths must be >= 0");
  for (std::size_t q = begin; q < begin + grid.size(); ++q)
    require(ps.k_n[q] == ps.k_n[begin] && ps.k_s[q] == ps.k_s[begin] && ps.mu[q] == ps.mu[begin],
            "all membrane balls must share k_n, k_s and mu");
  grid_ = grid;
  begin_ = begin;
  nb_ = grid.size();
  require(tension_ratio > 0 && tension_ratio <= 1, "tension_ratio must be in (0, 1]");
  k_n_ = k::series_stiffness(ps.k_n[begin], ps.k_n[begin]);
  k_t_ = tension_ratio == 1 ? k_n_ : k_n_ * tension_ratio;
  k_s_ = k::series_stiffness(ps.k_s[begin], ps.k_s[begin]);
  mu_ = ps.mu[begin];
  strength_n_ = strength_n, strength_s_ = strength_s;
  const std::size_t m = kSlots * nb_;
  for (auto* v : {&fs_x, &fs_y, &fs_z}) v->assign(m, Real(0));
  for (auto* v : {&n_x, &n_y, &n_z, &overlap}) v->clear();
  is_intact.assign(m, 0);
  for (std::size_t b = 0; b < nb_; ++b)
    for (std::size_t s = 0; s < kSlots; ++s) is_intact[slot_index(b, s)] = has_slot(b, s) ? 1 : 0;
  mode_.assign(m, 0);
  bond_r.assign(ps.radius.begin() + static_cast<std::ptrdiff_t>(begin),
                ps.radius.begin() + static_cast<std::ptrdiff_t>(begin + nb_));
  n_intact_ = size();
  log_.clear();
  elastic_ = released_ = slip_ = 0;
}

template <bool Rotation, bool Energy, bool Tension, bool FirstOrder, bool Cut>
void RingBonds::block_pass(core::Simulation& sim, std::size_t blk, Apply apply) {
  auto& ps = sim.particles();
  Body body{ps.x.data(),  ps.y.data(),  ps.z.data(),  ps.vx.data(),  ps.vy.data(), ps.vz.data(),
            ps.wx.data(), ps.wy.data(), ps.wz.data(), bond_r.data(), begin_,       0.0};
  const bool keep = keep_overlap;
  const StateView st{fs_x.data(),
                     fs_y.data(),
                     fs_z.data(),
                     keep ? n_x.data() : nullptr,
                     keep ? n_y.data() : nullptr,
                     keep ? n_z.data() : nullptr,
                     is_intact.data(),
                     mode_.data()};
  // (1 - 1e-9)^2 margin: f2 < safe2 implies the correctly rounded sqrt(f2) < strength_s.
  const Real safe = strength_s_ * (1 - 1e-9);
  const Consts cst{k_n_,
                   k_s_,
                   mu_,
                   sim.params().dt,
                   strength_n_,
                   strength_s_,
                   k_t_,
                   safe * safe,
                   interrow_compression_ratio,
                   interrow_shear_elastic ? Real(1) : interrow_compression_ratio,
                   interrow_shear_elastic ? interrow_shear_ratio : Real(1)};
  // Lane blocks of kLanes columns (whatever the SIMD width W: kLanes / W batches each), so that the
  // columns done in lanes, the scalar ones and the energy sums' order do not depend on the ISA.
  const std::size_t cols = grid_.cols, rows = grid_.rows, L = k::kLanes, W = k::kBatch;
  const std::size_t r0 = blk * grain_rows, r1 = std::min(rows, r0 + grain_rows);
  // Outputs of the slots of two rows (the row being done and the one below it, which its gather
  // needs), per thread: the row's slots are gathered right after they are computed, while they are
  // hot in cache; 40 kB for the reference membrane instead of a block's 160 kB (8 rows). (No speed
  // change measured on the 2-core VM against gathering after the whole block, but a quarter of the
  // scratch.)
  // Row `row` is at local offset lrow(row) = (row % 2) * cols.
  thread_local std::vector<Real> scratch;
  if (scratch.size() < kOutComponents * kSlots * 2 * cols) scratch.resize(kOutComponents * kSlots * 2 * cols);
  const OutView sc = out_view(scratch.data(), 2 * cols);
  auto lrow = [cols](std::size_t row) { return (row % 2) * cols; };
  thread_local std::vector<Real> geom;
  if (geom.size() < kGeomComponents * cols) geom.resize(kGeomComponents * cols);
  Real* const g0 = geom.data();
  const GeomRow gr{g0,
                   g0 + cols,
                   g0 + 2 * cols,
                   g0 + 3 * cols,
                   g0 + 4 * cols,
                   g0 + 5 * cols,
                   g0 + 6 * cols,
                   g0 + 7 * cols,
                   g0 + 8 * cols,
                   g0 + 9 * cols,
                   g0 + 10 * cols};
  std::vector<core::BreakRecord>& broken = blk_broken_[blk];
  broken.clear();
  const Applied ap{ps.ax.data(),   ps.ay.data(),   ps.az.data(),   ps.atx.data(),  ps.aty.data(),  ps.atz.data(),
                   res_.fx.data(), res_.fy.data(), res_.fz.data(), res_.tx.data(), res_.ty.data(), res_.tz.data()};
  const std::size_t e = kOutComponents * kSlots * cols;
  const OutView first = out_view(edge_.data() + (2 * blk) * e, cols),
                top = out_view(edge_.data() + (2 * blk + 1) * e, cols);
  auto copy = [&](const OutView& to, std::size_t s, std::size_t row) {  // one row of a slot, 7 contiguous runs
    const std::size_t q = sc.at(s, lrow(row)), t = to.at(s, 0), bytes = cols * sizeof(Real);
    std::memcpy(to.f_x + t, sc.f_x + q, bytes), std::memcpy(to.f_y + t, sc.f_y + q, bytes);
    std::memcpy(to.f_z + t, sc.f_z + q, bytes), std::memcpy(to.m_x + t, sc.m_x + q, bytes);
    std::memcpy(to.m_y + t, sc.m_y + q, bytes), std::memcpy(to.m_z + t, sc.m_z + q, bytes);
    std::memcpy(to.un + t, sc.un + q, bytes);
  };
  k::LaneSums<RealBatch> e_vec;
  Real e_sc = 0, e_slip = 0;
  bool broke = false;
  auto scalar = [&]<bool SC>(std::size_t bb, std::size_t s, std::size_t partner_ball) {
    const std::size_t row = bb / cols;
    const std::size_t kk = slot_index(bb, s), lo = sc.at(s, lrow(row) + (bb - row * cols));
    if (is_intact[kk])
      broke |= intact_lanes<Rotation, Energy, Tension, FirstOrder, SC, Real>(begin_ + bb, begin_ + partner_ball, kk, lo,
                                                                             body, st, sc, cst, e_sc);
    else
      broken_bond<Rotation, Energy, FirstOrder>(begin_ + bb, begin_ + partner_ball, kk, lo, body, st, sc, cst, e_sc,
                                                e_slip);
  };
  for (std::size_t row = r0; row < r1; ++row) {
    const std::size_t o = row * cols, lr = lrow(row);
    const bool even = row % 2 == 0;
    const std::size_t n_slots = row + 1 < rows ? kSlots : 1;
    if constexpr (Cut)
      if (row + 1 < rows) body.dz0_sq = interrow_dz[row] * interrow_dz[row];
    // 1. The row's slot forces and breakage tests.
    broke = false;
    for (std::size_t s = 0; s < n_slots; ++s) {
      // Columns [lo, hi) have the partner at ball + off (no wrap).
      std::size_t off = 1, lo = 0, hi = cols - 1;
      if (s == up_a) off = even ? cols - 1 : cols, lo = even ? 1 : 0, hi = cols;
      if (s == up_b) off = even ? cols : cols + 1, lo = 0, hi = even ? cols : cols - 1;
      auto all_intact = [&](std::size_t kk) {  // the 8 flags (0 or 1) of a lane block, as one word
        static_assert(k::kLanes == 8);
        std::uint64_t w;
        std::memcpy(&w, is_intact.data() + kk, 8);
        return w == 0x0101010101010101ull;
      };
      // The slot's columns, with the compression cut for the bonds between rows (the Cut variant).
      auto slot_pass = [&]<bool SC>() {
        for (std::size_t c = 0; c < lo; ++c) scalar.template operator()<SC>(o + c, s, partner(o + c, s));
        const std::size_t c_end = lo + (hi - lo) / L * L;
        if constexpr (FirstOrder) {
          // Geometry and forces in one loop: the first-order body is short enough for the
          // out-of-order window, and the geometry scratch's 8 stores + 8 loads per lane block go.
          for (std::size_t c = lo; c < c_end; c += L) {
            const std::size_t bb = o + c, kk = slot_index(bb, s);
            if (all_intact(kk)) [[likely]] {
              for (std::size_t q = 0; q < k::kSubBatches; ++q) {
                const std::size_t w = q * W;
                broke |= force_lanes<Rotation, Energy, Tension, FirstOrder, SC, RealBatch>(
                    geom_lanes<Rotation, FirstOrder, RealBatch, SC>(begin_ + bb + w, begin_ + bb + w + off, body,
                                                                    cst.dt),
                    kk + w, sc.at(s, lr + c + w), st, sc, cst, e_vec.part[q]);
              }
            } else {
              for (std::size_t l = 0; l < L; ++l) scalar.template operator()<SC>(bb + l, s, bb + l + off);
            }
          }
        } else {
          for (std::size_t c = lo; c < c_end; c += W)
            store_geom<FirstOrder>(
                gr, c,
                geom_lanes<Rotation, FirstOrder, RealBatch, SC>(begin_ + o + c, begin_ + o + c + off, body, cst.dt));
          for (std::size_t c = lo; c < c_end; c += L) {
            const std::size_t bb = o + c, kk = slot_index(bb, s);
            if (all_intact(kk)) [[likely]] {
              for (std::size_t q = 0; q < k::kSubBatches; ++q) {
                const std::size_t w = q * W;
                broke |= force_lanes<Rotation, Energy, Tension, FirstOrder, SC, RealBatch>(
                    load_geom<FirstOrder, RealBatch>(gr, c + w), kk + w, sc.at(s, lr + c + w), st, sc, cst,
                    e_vec.part[q]);
              }
            } else {
              for (std::size_t l = 0; l < L; ++l) scalar.template operator()<SC>(bb + l, s, bb + l + off);
            }
          }
        }
        std::size_t c = c_end;
        for (; c < hi; ++c) scalar.template operator()<SC>(o + c, s, o + c + off);
        for (c = hi; c < cols; ++c) scalar.template operator()<SC>(o + c, s, partner(o + c, s));
      };
      if (Cut && s != east) slot_pass.template operator()<Cut>();
      else slot_pass.template operator()<false>();
    }
    if constexpr (Energy) {  // per row, so that the totals do not depend on the blocks
      row_el_[row] = e_vec.sum() + e_sc, row_slip_[row] = e_slip, row_released_[row] = 0;
      e_vec = k::LaneSums<RealBatch>{}, e_sc = 0, e_slip = 0;
    }
    // 2. Breakage of the row's bonds, in (ball, slot) order (BondStore's semantics: a contact bond
    // becomes a frictional contact; if it is open its force, moment and energy are dropped at once).
    // Rows in order: the block's failures in (ball, slot) order.
    if (broke) {
      for (std::size_t bb = o; bb < o + cols; ++bb)
        for (std::size_t s = 0; s < kSlots; ++s) {
          const std::size_t kk = slot_index(bb, s);
          if (mode_[kk] == 0) continue;
          const std::size_t a = begin_ + bb, q = begin_ + partner(bb, s), lo = sc.at(s, lr + (bb - o));
          const Real u_n = sc.un[lo];
          core::BreakRecord rec;
          rec.step = sim.step_count();
          rec.mode = static_cast<BreakMode>(mode_[kk]);
          rec.bond = kk;
          rec.id_a = ps.id[a], rec.id_b = ps.id[q];
          const Real ex = ps.x[q] - ps.x[a], ey = ps.y[q] - ps.y[a], ez = ps.z[q] - ps.z[a];
          const Real d = std::sqrt(ex * ex + ey * ey + ez * ez);
          const Real f = d > 0 ? (ps.radius[a] - 0.5 * u_n) / d : Real(0);
          rec.x = ps.x[a] + f * ex, rec.y = ps.y[a] + f * ey, rec.z = ps.z[a] + f * ez;
          is_intact[kk] = 0;
          mode_[kk] = 0;
          if (u_n < 0) {
            const Real fn = k_t_ * u_n;  // stretched: the tension spring
            const Real f2 = fs_x[kk] * fs_x[kk] + fs_y[kk] * fs_y[kk] + fs_z[kk] * fs_z[kk];
            rec.energy = k::detail::safe_half_sq_over(fn * fn, k_t_) + k::detail::safe_half_sq_over(f2, k_s_);
            if constexpr (Energy) row_released_[row] += rec.energy;
            for (auto* v : {&fs_x, &fs_y, &fs_z}) (*v)[kk] = 0;
            sc.f_x[lo] = sc.f_y[lo] = sc.f_z[lo] = sc.m_x[lo] = sc.m_y[lo] = sc.m_z[lo] = 0;
          }
          broken.push_back(rec);
        }
    }
    if (keep_overlap)
      for (std::size_t s = 0; s < n_slots; ++s)
        for (std::size_t c = 0; c < cols; ++c) overlap[slot_index(o + c, s)] = sc.un[sc.at(s, lr + c)];
    // 3. The row's resultants (its down-neighbours' slots are the row below's, done just before), or
    // for the block's first row the edge buffer (gathered by edge_pass with the block below's top row).
    if (row == r0) {
      for (std::size_t s = 0; s < n_slots; ++s) copy(first, s, row);
    } else {
      gather_row<Rotation, Energy>(row, grid_, begin_, bond_r.data(), sc, lr, sc, lrow(row - 1), ap, apply);
    }
    // 4. The block's top row's up slots, for the block above.
    if (row + 1 == r1 && r1 < rows) copy(top, up_a, row), copy(top, up_b, row);
  }
}

template <bool Rotation, bool Energy> void RingBonds::edge_pass(core::Simulation& sim, std::size_t blk, Apply apply) {
  auto& ps = sim.particles();
  const std::size_t cols = grid_.cols, row = blk * grain_rows;
  const std::size_t e = kOutComponents * kSlots * cols;
  const OutView first = out_view(edge_.data() + (2 * blk) * e, cols);
  const OutView below = blk > 0 ? out_view(edge_.data() + (2 * blk - 1) * e, cols) : first;
  const Applied ap{ps.ax.data(),   ps.ay.data(),   ps.az.data(),   ps.atx.data(),  ps.aty.data(),  ps.atz.data(),
                   res_.fx.data(), res_.fy.data(), res_.fz.data(), res_.tx.data(), res_.ty.data(), res_.tz.data()};
  gather_row<Rotation, Energy>(row, grid_, begin_, bond_r.data(), first, 0, below, 0, ap, apply);
}

template <bool Rotation, bool Energy, bool Tension, bool FirstOrder, bool Cut>
void RingBonds::compute_impl(core::Simulation& sim, Apply apply) {
  const std::size_t nblk = n_blocks();
  blk_broken_.resize(nblk);
  if (keep_overlap && overlap.size() != kSlots * nb_)
    for (auto* v : {&overlap, &n_x, &n_y, &n_z}) v->assign(kSlots * nb_, Real(0));
  if constexpr (Energy)
    for (auto* v : {&row_el_, &row_slip_, &row_released_}) v->resize(grid_.rows);
  edge_.resize(2 * nblk * kOutComponents * kSlots * grid_.cols);
  if constexpr (Energy)
    for (auto* v : {&res_.fx, &res_.fy, &res_.fz, &res_.tx, &res_.ty, &res_.tz}) v->resize(nb_);
  // Blocks: slot forces, breakage, resultants of all rows but the first, edge buffers.
  k::for_each_block(nblk, 1, [&](k::BlockRange br) {
    for (std::size_t blk = br.begin; blk < br.end; ++blk)
      block_pass<Rotation, Energy, Tension, FirstOrder, Cut>(sim, blk, apply);
  });
  // Breakage log and counters in block order, energy partials in row order.
  for (const auto& broken : blk_broken_) {
    log_.insert(log_.end(), broken.begin(), broken.end());
    n_intact_ -= broken.size();
  }
  Real released = 0, el = 0, sl = 0;
  if constexpr (Energy)
    for (std::size_t row = 0; row < grid_.rows; ++row)
      released += row_released_[row], el += row_el_[row] - row_released_[row], sl += row_slip_[row];
  // The first row of every block.
  k::for_each_block(nblk, 1, [&](k::BlockRange br) {
    for (std::size_t blk = br.begin; blk < br.end; ++blk) edge_pass<Rotation, Energy>(sim, blk, apply);
  });
  released_ = released;  // (booked only with track_energy)
  slip_ = sl;
  if constexpr (Energy) elastic_ = el;
}

void RingBonds::compute(core::Simulation& sim, Apply apply) {
  if (nb_ == 0) return;
  const auto& ps = sim.particles();
  if (begin_ + nb_ > ps.size()) throw InvalidInput("ring bonds: the membrane block is out of range");
  const bool rot = sim.params().has_rotation, en = sim.params().track_energy;
  // Variants chosen here, once per call: rotation, energy bookkeeping, a tension spring of its own.
  // and the shear rotation (exact or first order).
  const bool ten = k_t_ != k_n_, fo = shear_rotation == ShearRotation::first_order;
  const bool cut = latex_interrow;
  auto run = [&]<bool R, bool E, bool T>() {
    if (cut) fo ? compute_impl<R, E, T, true, true>(sim, apply) : compute_impl<R, E, T, false, true>(sim, apply);
    else fo ? compute_impl<R, E, T, true, false>(sim, apply) : compute_impl<R, E, T, false, false>(sim, apply);
  };
  auto with_tension = [&]<bool R, bool E>() {
    ten ? run.template operator()<R, E, true>() : run.template operator()<R, E, false>();
  };
  auto with_energy = [&]<bool R>() {
    en ? with_tension.template operator()<R, true>() : with_tension.template operator()<R, false>();
  };
  rot ? with_energy.template operator()<true>() : with_energy.template operator()<false>();
}

std::vector<Real> RingBonds::axial_force_profile(const core::Simulation& sim) const {
  const auto& ps = sim.particles();
  const std::size_t cols = grid_.cols;
  std::vector<Real> out(grid_.rows > 0 ? grid_.rows - 1 : 0, Real(0));
  for (std::size_t row = 0; row + 1 < grid_.rows; ++row) {
    Real sum = 0;
    for (std::size_t c = 0; c < cols; ++c)
      for (std::size_t s : {std::size_t(up_a), std::size_t(up_b)}) {
        const std::size_t bb = row * cols + c, kk = slot_index(bb, s), pb = partner(bb, s);
        const std::size_t a = begin_ + bb, q = begin_ + pb;
        const Real ex = ps.x[q] - ps.x[a], ey = ps.y[q] - ps.y[a], ez = ps.z[q] - ps.z[a];
        const Real d = std::sqrt(ex * ex + ey * ey + ez * ez);
        if (!(d > 0)) continue;
        Real u_n = bond_r[bb] + bond_r[pb] - d;
        if (latex_interrow) {  // as geom_lanes
          const Real dr =
              std::sqrt(ps.x[q] * ps.x[q] + ps.y[q] * ps.y[q]) - std::sqrt(ps.x[a] * ps.x[a] + ps.y[a] * ps.y[a]);
          const Real c2 = std::max(Real(0), ex * ex + ey * ey - dr * dr);
          u_n = std::sqrt(c2 + interrow_dz[row] * interrow_dz[row]) - d;
        }
        Real k_eff = u_n < 0 ? k_t_ : k_n_;
        if (latex_interrow && u_n > 0 && is_intact[kk]) k_eff = interrow_compression_ratio * k_n_;
        if (!is_intact[kk] && u_n < 0) continue;  // an open broken bond carries nothing
        sum += k_eff * u_n * ez / d + fs_z[kk];   // z of the force on the upper ball B
      }
    out[row] = sum;
  }
  return out;
}

void RingBonds::add_stiffness(const core::Simulation& sim, std::span<Real> k_tr, std::span<Real> k_rot) const {
  const auto& ps = sim.particles();
  for (std::size_t bb = 0; bb < nb_; ++bb)
    for (std::size_t s = 0; s < kSlots; ++s) {
      if (!has_slot(bb, s)) continue;
      const std::size_t kk = slot_index(bb, s);
      const std::size_t a = begin_ + bb, q = begin_ + partner(bb, s);
      const Real ex = ps.x[q] - ps.x[a], ey = ps.y[q] - ps.y[a], ez = ps.z[q] - ps.z[a];
      const Real ra = bond_r[bb], rq = bond_r[partner(bb, s)];
      const Real u_n = ra + rq - std::sqrt(ex * ex + ey * ey + ez * ez);
      if (!is_intact[kk] && u_n < 0) continue;  // an open broken contact bond has no stiffness
      const Real la = ra - 0.5 * u_n, lb = rq - 0.5 * u_n;
      const Real kt = std::max(k_n_, k_t_) + k_s_;  // the stiffer normal spring bounds the timestep
      k_tr[a] += kt, k_tr[q] += kt;
      k_rot[a] += k_s_ * la * la, k_rot[q] += k_s_ * lb * lb;
    }
}

void RingBonds::book_energy(core::Simulation& sim, const core::InternalForces& in) {
  if (nb_ == 0 || !sim.params().track_energy) return;
  core::EnergyLedger& led = sim.energy_ledger();
  led.elastic_bonds += elastic_;
  led.released_bonds += released_;
  led.dissipated_friction += slip_;
  const std::span<Real> out[6] = {in.fx, in.fy, in.fz, in.tx, in.ty, in.tz};
  const std::vector<Real>* ring[6] = {&res_.fx, &res_.fy, &res_.fz, &res_.tx, &res_.ty, &res_.tz};
  for (std::size_t a = 0; a < 6; ++a) {
    if (out[a].size() < begin_ + nb_) continue;
    const std::vector<Real>& rb = *ring[a];
    for (std::size_t b = 0; b < nb_; ++b) out[a][begin_ + b] += rb[b];
  }
}

namespace {
/// Slot arrays in the canonical checkpoint order k = slot * n_balls + ball (files do not depend on
/// the kernel's layout), and back.
template <class V, class Index> V to_canonical(const V& v, std::size_t nb, std::size_t slots, Index&& slot_index) {
  V out(v.size());
  for (std::size_t s = 0; s < slots; ++s)
    for (std::size_t b = 0; b < nb; ++b) out[s * nb + b] = v[slot_index(b, s)];
  return out;
}
template <class V, class Index> void from_canonical(V& v, std::size_t nb, std::size_t slots, Index&& slot_index) {
  const V in = v;
  for (std::size_t s = 0; s < slots; ++s)
    for (std::size_t b = 0; b < nb; ++b) v[slot_index(b, s)] = in[s * nb + b];
}
}  // namespace

namespace {
constexpr std::uint32_t kRingBondsVersion = 1;  // archive.hpp: bump when the meaning of stored data changes
}  // namespace

/// The fields of the ring bonds' section, one list for saving and loading (friend of RingBonds); the
/// slot arrays in the canonical order (to_canonical).
struct RingBondsFields {
  template <class V, class R, class A, class B>
  static void ring_bonds(V& v, R& r, A& fs_x, A& fs_y, A& fs_z, B& intact) {
    v("grid", r.grid_), v("begin", r.begin_), v("k_n", r.k_n_), v("k_t", r.k_t_), v("k_s", r.k_s_), v("mu", r.mu_);
    v("strength_n", r.strength_n_), v("strength_s", r.strength_s_);
    v("fs_x", fs_x), v("fs_y", fs_y), v("fs_z", fs_z), v("is_intact", intact), v("n_intact", r.n_intact_);
    v("log", r.log_), v("elastic", r.elastic_), v("bond_r", r.bond_r);
    v("interrow_compression_ratio", r.interrow_compression_ratio), v("interrow_dz", r.interrow_dz);
    v("latex_interrow", r.latex_interrow), v("interrow_shear_elastic", r.interrow_shear_elastic);
    v("interrow_shear_ratio", r.interrow_shear_ratio);
  }
};

void RingBonds::save_state(core::OutArchive& ar) const {
  auto idx = [this](std::size_t b, std::size_t s) { return slot_index(b, s); };
  const auto cx = to_canonical(fs_x, nb_, kSlots, idx), cy = to_canonical(fs_y, nb_, kSlots, idx);
  const auto cz = to_canonical(fs_z, nb_, kSlots, idx);
  const auto ci = to_canonical(is_intact, nb_, kSlots, idx);
  ar.section("ring_bonds", kRingBondsVersion,
             [&](core::FieldWriter& v) { RingBondsFields::ring_bonds(v, *this, cx, cy, cz, ci); });
}

void RingBonds::load_state(core::InArchive& ar) {
  ar.section("ring_bonds", kRingBondsVersion, [&](core::FieldReader& v) {
    RingGrid g{};
    std::uint64_t begin = 0;
    v("grid", g), v("begin", begin);
    if (nb_ == 0 && g.rows >= 1 && g.cols >= 3 && g.rows < (std::size_t(1) << 20) && g.cols < (std::size_t(1) << 20)) {
      grid_ = g;  // a default-constructed object
      begin_ = static_cast<std::size_t>(begin);
      nb_ = grid_.size();
    }
    if (g.rows != grid_.rows || g.cols != grid_.cols || begin != begin_)
      throw core::ArchiveError(ar.origin() + ": ring bonds of a " + std::to_string(g.rows) + " x " +
                               std::to_string(g.cols) + " membrane at " + std::to_string(begin) + ", this one is " +
                               std::to_string(grid_.rows) + " x " + std::to_string(grid_.cols) + " at " +
                               std::to_string(begin_));
    RingBondsFields::ring_bonds(v, *this, fs_x, fs_y, fs_z, is_intact);
  });
  if (latex_interrow && interrow_dz.size() + 1 != grid_.rows)
    throw core::ArchiveError(ar.origin() + ": ring bonds: row spacings of the wrong size");
  const std::size_t m = kSlots * nb_;
  if (bond_r.size() != nb_ || !(interrow_compression_ratio >= 0 && interrow_compression_ratio <= 1) ||
      !(interrow_shear_ratio > 0 && interrow_shear_ratio <= 1))
    throw core::ArchiveError(ar.origin() +
                             ": ring bonds: bond radii of the wrong size, a compression ratio out of [0, 1] or a "
                             "shear ratio out of (0, 1]");
  for (const auto* v : {&fs_x, &fs_y, &fs_z})
    if (v->size() != m) throw core::ArchiveError(ar.origin() + ": ring bonds: slot arrays of the wrong size");
  if (is_intact.size() != m || n_intact_ > size())
    throw core::ArchiveError(ar.origin() + ": ring bonds: inconsistent intact flags");
  auto idx = [this](std::size_t b, std::size_t s) { return slot_index(b, s); };
  for (auto* v : {&fs_x, &fs_y, &fs_z}) from_canonical(*v, nb_, kSlots, idx);
  from_canonical(is_intact, nb_, kSlots, idx);
  for (auto* v : {&n_x, &n_y, &n_z, &overlap}) v->clear();
  mode_.assign(m, 0);
  released_ = slip_ = 0;
}

}  // namespace dem::membrane
