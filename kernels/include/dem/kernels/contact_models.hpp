// Contact laws: the building blocks (series rule, frame-objective rotation of a history vector,
// Coulomb limit) and the laws themselves, each once, templated on T = Real or an xsimd batch:
// the linear PFC 3.1 law (docs/model.md §4.1-4.3), Hertz-Mindlin with Tsuji damping (§4.14) and the
// type C rolling resistance of Ai et al. (2011) (§4.15). A ContactLaw<Model, Rolling> is what the
// pair, wall and broken-bond kernels are templated on (HOOMD's evaluator, LAMMPS GRANULAR's
// sub-models); the concepts below check a model's interface where it is defined.
#pragma once
#include <array>
#include <concepts>
#include <cstddef>
#include <type_traits>
#include "dem/kernels/detmath.hpp"
#include "dem/kernels/simd.hpp"

namespace dem::kernels {

/// Series combination of two spring stiffnesses (PFC rule), K = ka kb / (ka + kb) [N/m].
/// Returns 0 when both are 0.
inline Real series_stiffness(Real ka, Real kb) noexcept {
  const Real s = ka + kb;
  return s > 0 ? ka * kb / s : Real(0);
}

/// Carries a shear vector fs (perpendicular to n_old) into the plane of n_new (docs/model.md §4.1,
/// steps 1-3): the exact rotation taking n_old to n_new (Rodrigues without trigonometry), then a
/// rotation about n_new by angle phi (mean spin of the pair times dt), then removal of any
/// residual normal component with the pre-projection magnitude restored.
/// Costs ~45 flops, usually no division or sqrt (see the two fast paths), 1 sincos. The overload below takes sin(phi),
/// cos(phi) precomputed (bonds rotate two vectors with the same phi); both give bitwise the same result.
template <class T>
inline void rotate_shear(Vec3<T>& fs, const Vec3<T>& n_old, const Vec3<T>& n, const T& s_phi, const T& c_phi) noexcept;
template <class T>
inline void rotate_shear(Vec3<T>& fs, const Vec3<T>& n_old, const Vec3<T>& n, const T& phi) noexcept {
  T s_phi, c_phi;
  vsincos(phi, s_phi, c_phi);
  rotate_shear(fs, n_old, n, s_phi, c_phi);
}
template <class T>
inline void rotate_shear(Vec3<T>& fs, const Vec3<T>& n_old, const Vec3<T>& n, const T& s_phi, const T& c_phi) noexcept {
  // Step 1: rotation taking n_old to n. k = n_old x n (|k| = sin a), c = cos a.
  const Vec3<T> k = cross(n_old, n);
  const T c = dot(n_old, n);
  const T one_plus_c = c + T(1);
  // Guard: n_old == -n (never happens for a persisting contact) or n_old == 0 (new contact).
  const auto ok = one_plus_c > T(1e-12);
  // 1 / (1 + c) = 1 / (2 - e), e = 1 - c (exact for c in [0.5, 1]): per step the normal turns by
  // ~1e-5 rad, e ~ 1e-10, and 0.5 (1 + e/2 + e^2/4) is exact to double precision below e = 1e-6 (the
  // next term is e^3/16 < 1e-19); that saves a vector division per contact.
  // Each lane takes the series or the division by its own e, so a contact's result does not depend
  // on its lane neighbours (scalar == SIMD).
  const T e = T(1) - c;
  const auto small = e < T(1e-6);
  T inv_1pc = T(0.5) * (T(1) + e * (T(0.5) + e * T(0.25)));
  if (!all_lanes(small)) [[unlikely]]
    inv_1pc = select(small, inv_1pc, select(ok, T(1) / select(ok, one_plus_c, T(1)), T(0)));
  const T kf = dot(k, fs);
  const Vec3<T> kxf = cross(k, fs);
  Vec3<T> r{c * fs.x + kxf.x + k.x * kf * inv_1pc, c * fs.y + kxf.y + k.y * kf * inv_1pc,
            c * fs.z + kxf.z + k.z * kf * inv_1pc};
  r.x = select(ok, r.x, fs.x);
  r.y = select(ok, r.y, fs.y);
  r.z = select(ok, r.z, fs.z);
  // Step 2: rotation about n by phi (r is perpendicular to n up to round-off).
  const Vec3<T> nxr = cross(n, r);
  r = Vec3<T>{c_phi * r.x + s_phi * nxr.x, c_phi * r.y + s_phi * nxr.y, c_phi * r.z + s_phi * nxr.z};
  // Step 3: project into the plane and restore the magnitude (prevents drift over millions of steps).
  const T mag2 = dot(r, r);
  const T rn = dot(r, n);
  Vec3<T> p{r.x - rn * n.x, r.y - rn * n.y, r.z - rn * n.z};
  // The restoring factor is sqrt(mag2 / (mag2 - rn^2)) = 1 + rn^2 / (2 mag2) + ..., which rounds to
  // exactly 1 when rn^2 <= 1e-17 mag2. r is perpendicular to n up to round-off (the rotation carries
  // the plane of n_old onto that of n), so that is the common case: no division and no square root.
  // (Per lane, as above.)
  const auto unit = rn * rn <= T(1e-17) * mag2;
  if (all_lanes(unit)) [[likely]] {
    fs = p;
    return;
  }
  const T p2 = dot(p, p);
  const auto has = p2 > T(0);
  const T scale = select(unit, T(1), select(has, vsqrt(mag2 / select(has, p2, T(1))), T(0)));
  fs = Vec3<T>{p.x * scale, p.y * scale, p.z * scale};
}

/// Coulomb limit: if |fs| > fmax (fmax >= 0) scale fs to fmax. Returns the frictional dissipation of
/// this step [J]: the friction force times the slip, fmax (|fs_trial| - fmax) / ks (PFC's slip work).
template <class T> inline T coulomb_limit(Vec3<T>& fs, const T& fmax, const T& ks) noexcept {
  const T f2 = dot(fs, fs);
  const auto slip = f2 > fmax * fmax;
  const T mag = vsqrt(f2);
  const T scale = select(slip, fmax / select(slip, mag, T(1)), T(1));
  fs = Vec3<T>{fs.x * scale, fs.y * scale, fs.z * scale};
  const auto ks_pos = ks > T(0);
  return select(slip && ks_pos, fmax * (mag - fmax) / select(ks_pos, ks, T(1)), T(0));
}

// --- contact laws ----------------------------------------------------------------------------------
// A law is a ContactModel (normal and tangential springs, dashpots, energy, stiffness: they share the
// overlap and the pair constants) combined with a RollingModel in ContactLaw<Model, Rolling>. A model
// is a struct with Params (plain data, SI, per scene), Constants<T> (per pair, built once per
// neighbour rebuild by pair_constants, stored as SoA columns, loaded per lane block) and static
// member templates on T = Real or a batch, so that one expression serves the SIMD lanes, the scalar
// tails, the wall kernel and the broken-bond fallbacks. Models own no history: the shear force (and
// the rolling torque) come in as references that the kernel loads, carries into the new contact
// plane (rotate_shear) and stores.

/// One body of a contact as a law's constant builder sees it, SI. A wall has zero curvature and no
/// inverse mass or inertia.
struct ContactBody {
  Real k_n = 0, k_s = 0;  ///< linear spring stiffness of the ball or wall [N/m] (LinearSpring)
  Real mu = 0;            ///< friction coefficient (a contact takes the smaller of its two)
  Real inv_radius = 0;    ///< 1/R [1/m]; 0 for a wall
  Real inv_mass = 0;      ///< 1/m [1/kg]; 0 for a wall or a ball whose translation is fixed
  Real inv_inertia = 0;   ///< 1/I [1/(kg m^2)]; 0 for a wall or a ball whose spin is fixed
};
/// The bodies A and B of a contact (for a wall contact A is the wall) and its effective mass m* [kg]
/// as the caller defines it (pairs: 1/(1/m_A + 1/m_B); wall contacts: the ball's mass).
struct ContactPair {
  ContactBody a, b;
  Real m_eff = 0;
};

/// The springs of a contact at overlap U_n: the elastic normal force on B along n [N] (> 0 in
/// compression; any value for U_n < 0, where the contact is inactive) and the tangent stiffness of
/// the shear spring for this step's increment [N/m].
template <class T> struct Springs { T f_n, k_t; };
/// Dashpot coefficients at overlap U_n [N s/m] (the viscous variant).
template <class T> struct Dashpots { T c_n, c_t; };
/// Tangent stiffnesses of an active contact at its overlap, for the critical timestep (§4.7) and the
/// servo gain (§4.9): normal dF_n/dU_n [N/m], shear [N/m], rolling [N m/rad] (0 without rolling).
struct Stiffness {
  Real k_n = 0, k_t = 0, k_r = 0;
};
/// A ball's set-up stiffness before contacts exist (Simulation::nominal_timestep, §4.7): translational
/// [N/m], rotational [N m/rad], and the shear stiffness of one contact with a like ball [N/m].
struct NominalStiffness {
  Real k_tr = 0, k_rot = 0, k_t_like = 0;
};

/// Per-pair constant columns (SoA): column q holds constant q of the law's Constants::members list.
inline constexpr std::size_t kMaxContactConstants = 8;
using ConstantColumns = std::array<const Real*, kMaxContactConstants>;
using MutableConstantColumns = std::array<Real*, kMaxContactConstants>;

/// The number of per-pair constants a Constants struct lists.
template <class C> constexpr std::size_t count_members() noexcept {
  std::size_t n = 0;
  C c{};
  C::members(c, [&n](auto&) { ++n; });
  return n;
}

/// A normal + tangential contact model (see the block comment above). `mu` is a constant of every
/// model: the Coulomb limit mu max(F_n, 0) is applied by contact_force.
template <class M>
concept ContactModel = requires(const typename M::Params& prm, const ContactPair& q,
                                const typename M::template Constants<Real>& k,
                                const typename M::template Constants<RealBatch>& kb, Real u, RealBatch ub,
                                const Vec3<Real>& f, const Vec3<RealBatch>& fb, const ContactBody& body, int z) {
  { M::name } -> std::convertible_to<const char*>;
  { M::pair_constants(prm, q, true) } -> std::same_as<typename M::template Constants<Real>>;
  { k.mu } -> std::convertible_to<Real>;
  { M::springs(k, u) } -> std::same_as<Springs<Real>>;
  { M::springs(kb, ub) } -> std::same_as<Springs<RealBatch>>;
  { M::dashpots(k, u) } -> std::same_as<Dashpots<Real>>;
  { M::dashpots(kb, ub) } -> std::same_as<Dashpots<RealBatch>>;
  { M::elastic_energy(k, Springs<Real>{u, u}, u, f) } -> std::same_as<Real>;
  { M::elastic_energy(kb, Springs<RealBatch>{ub, ub}, ub, fb) } -> std::same_as<RealBatch>;
  { M::stiffness(k, u) } -> std::same_as<Stiffness>;
  { M::nominal(prm, body, u, u, z) } -> std::same_as<NominalStiffness>;
};

/// A rolling-resistance model: `enabled` false costs nothing (no spin is loaded for it, no history).
template <class R>
concept RollingModel = requires(const typename R::Params& prm, const ContactPair& q) {
  { R::enabled } -> std::convertible_to<bool>;
  { R::name } -> std::convertible_to<const char*>;
  { R::pair_constants(prm, q) } -> std::same_as<typename R::template Constants<Real>>;
}
&&(!R::enabled || requires(const typename R::template Constants<RealBatch>& kb, RealBatch ub, const Vec3<RealBatch>& wb,
                           Vec3<RealBatch>& mb) { {R::torque(kb, ub, ub, wb, mb, Real(1))}; });

/// What a model's force update gives for one contact (or lanes of contacts).
template <class T> struct ContactForce {
  Springs<T> spring;  ///< elastic normal force and this step's shear stiffness
  T f_n;              ///< total normal force on B along n [N] (spring + dashpot)
  Vec3<T> f_visc;     ///< tangential dashpot force on B [N] (0 unless viscous)
  T e_slip, e_visc;   ///< this step's friction and dashpot dissipation [J]
};

/// The force update of a contact after its geometry (docs/model.md §4.1 step 4 onwards): `fs`, the
/// elastic shear force on B already carried into the current contact plane, is incremented by
/// -k_t V_s dt and Coulomb-limited at mu max(F_n,spring, 0); the viscous variant adds the dashpots,
/// F_n,d = -c_n V_n and F_s,d = -c_t V_s (no_tension: spring + dashpot normal force clipped at 0).
/// U_n [m], V_n = V.n [m/s], V_s [m/s] the tangential velocity of B's surface point, dt [s].
/// Cost (linear): ~20 flops, 1 sqrt (the Coulomb test), ~10 more with dashpots.
template <class Model, bool Viscous, class T>
[[gnu::always_inline]] inline ContactForce<T> contact_force(const typename Model::template Constants<T>& k,
                                                            const T& u_n, const T& v_n, const Vec3<T>& v_s, Vec3<T>& fs,
                                                            Real dt, bool no_tension) noexcept {
  ContactForce<T> out;
  out.spring = Model::springs(k, u_n);
  const T kdt = out.spring.k_t * T(dt);
  fs = Vec3<T>{fs.x - kdt * v_s.x, fs.y - kdt * v_s.y, fs.z - kdt * v_s.z};
  out.e_slip = coulomb_limit(fs, k.mu * vmax(out.spring.f_n, T(0)), out.spring.k_t);
  out.f_n = out.spring.f_n;
  out.f_visc = Vec3<T>{T(0), T(0), T(0)};
  out.e_visc = T(0);
  if constexpr (Viscous) {
    const Dashpots<T> d = Model::dashpots(k, u_n);
    // (vneg, not the batch's unary minus: the same bits as the scalar path for c = 0 too.)
    const T neg_c_n = vneg(d.c_n), neg_c_t = vneg(d.c_t);
    T fn_d = neg_c_n * v_n;
    if (no_tension) fn_d = vmax(fn_d, vneg(out.spring.f_n));
    out.f_n = out.spring.f_n + fn_d;
    out.f_visc = Vec3<T>{neg_c_t * v_s.x, neg_c_t * v_s.y, neg_c_t * v_s.z};
    out.e_visc = vneg(fn_d * v_n + dot(out.f_visc, v_s)) * T(dt);
  }
  return out;
}

namespace detail {
template <class T> inline T half_sq_over(const T& f2, const T& k) noexcept {  // f^2 / (2 k), 0 if k <= 0
  const auto pos = k > T(0);
  return select(pos, T(0.5) * f2 / select(pos, k, T(1)), T(0));
}
inline Real min_of(Real a, Real b) noexcept { return a < b ? a : b; }
inline Real effective_radius(const ContactPair& q) noexcept {  // R* = 1 / (1/R_A + 1/R_B) [m]
  const Real curv = q.a.inv_radius + q.b.inv_radius;
  return curv > 0 ? 1 / curv : Real(0);
}
}  // namespace detail

/// The linear PFC 3.1 contact (docs/model.md §4.1-4.3): F_n = K_n U_n, incremental shear spring
/// dF_s = -K_s V_s dt, Coulomb limit mu F_n; optional dashpots c = 2 beta sqrt(m* K).
/// Per pair (series rule): K_n = kn_A kn_B / (kn_A + kn_B), K_s likewise, mu = min(mu_A, mu_B).
/// Elastic energy F_n^2 / (2 K_n) + |F_s|^2 / (2 K_s).
struct LinearSpring {
  static constexpr const char* name = "linear";
  struct Params {
    Real beta_n = 0, beta_s = 0;  ///< dashpot fractions of critical damping, in [0, 1)
  };
  template <class T> struct Constants {
    T k_n, k_s;  ///< series stiffnesses K_n, K_s [N/m]
    T mu;        ///< friction coefficient
    T c_n, c_s;  ///< dashpot coefficients [N s/m] (0 unless viscous)
    template <class S, class F> static constexpr void members(S& s, F&& f) {
      f(s.k_n), f(s.k_s), f(s.mu), f(s.c_n), f(s.c_s);
    }
  };
  static Constants<Real> pair_constants(const Params& p, const ContactPair& q, bool viscous) noexcept {
    Constants<Real> k{series_stiffness(q.a.k_n, q.b.k_n), series_stiffness(q.a.k_s, q.b.k_s),
                      detail::min_of(q.a.mu, q.b.mu), 0, 0};
    if (viscous) {  // critical damping of the pair oscillator (§4.3): c = 2 beta sqrt(m* K)
      k.c_n = 2 * p.beta_n * std::sqrt(q.m_eff * k.k_n);
      k.c_s = 2 * p.beta_s * std::sqrt(q.m_eff * k.k_s);
    }
    return k;
  }
  template <class T> static Springs<T> springs(const Constants<T>& k, const T& u_n) noexcept {
    return {k.k_n * u_n, k.k_s};
  }
  template <class T> static Dashpots<T> dashpots(const Constants<T>& k, const T&) noexcept { return {k.c_n, k.c_s}; }
  template <class T>
  static T elastic_energy(const Constants<T>& k, const Springs<T>& s, const T&, const Vec3<T>& fs) noexcept {
    return detail::half_sq_over(s.f_n * s.f_n, k.k_n) + detail::half_sq_over(dot(fs, fs), k.k_s);
  }
  static Stiffness stiffness(const Constants<Real>& k, Real) noexcept { return {k.k_n, k.k_s, 0}; }
  /// z like balls (series K = k/2) and one contact with the stiffest wall (k_wall: its kn + ks).
  static NominalStiffness nominal(const Params&, const ContactBody& ball, Real radius, Real k_wall, int z) noexcept {
    return {0.5 * (ball.k_n + ball.k_s) * z + series_stiffness(ball.k_n + ball.k_s, k_wall),
            0.5 * ball.k_s * z * radius * radius, 0.5 * ball.k_s};
  }
};

/// Hertz-Mindlin (no-slip Mindlin) with Tsuji's damping, as in LIGGGHTS' hertz model and LAMMPS'
/// granular hertz/material + mindlin + tsuji (docs/model.md §4.14). With E* = 1/((1-nu_A^2)/E_A +
/// (1-nu_B^2)/E_B), G* = 1/(2(2-nu_A)(1+nu_A)/E_A + 2(2-nu_B)(1+nu_B)/E_B), R* = 1/(1/R_A + 1/R_B):
///   F_n = 4/3 E* sqrt(R*) U_n^{3/2},   dF_s = -k_t V_s dt,  k_t = 8 G* sqrt(R* U_n),  |F_s| <= mu F_n,
///   F_n,d = -gamma_n V_n, F_s,d = -gamma_t V_s,  gamma = -2 sqrt(5/6) beta sqrt(S m*),
///   S_n = 2 E* sqrt(R* U_n), S_t = 8 G* sqrt(R* U_n),  beta = ln e / sqrt(ln^2 e + pi^2).
/// Per scene: one material (E, nu) for every ball and wall (a wall has R = inf); the restitution
/// coefficient e sets the dashpots (viscous variant). Elastic energy 2/5 F_n U_n + |F_s|^2 / (2 k_t)
/// (the second term exact for a constant k_t only). Powers of U_n by square roots only (no libm).
struct HertzMindlin {
  static constexpr const char* name = "hertz_mindlin";
  struct Params {
    Real youngs_modulus = 70e9;  ///< E [Pa], > 0
    Real poisson_ratio = 0.3;    ///< nu, in [0, 0.5)
    Real restitution = 1;        ///< e, in (0, 1]; the dashpots of the viscous variant
    bool operator==(const Params&) const = default;
    /// Checkpoint fields (core/archive.hpp).
    template <class V> void fields(V& v) {
      v("youngs_modulus", youngs_modulus), v("poisson_ratio", poisson_ratio), v("restitution", restitution);
    }
  };
  template <class T> struct Constants {
    T k_n;       ///< 4/3 E* sqrt(R*) [N/m^1.5]: F_n = k_n U_n sqrt(U_n)
    T k_t;       ///< 8 G* sqrt(R*) [N/m^1.5]: k_t(U_n) = k_t sqrt(U_n)
    T mu;        ///< friction coefficient
    T c_n, c_t;  ///< gamma_n / U_n^{1/4}, gamma_t / U_n^{1/4} [N s/m^{5/4}] (0 unless viscous)
    template <class S, class F> static constexpr void members(S& s, F&& f) {
      f(s.k_n), f(s.k_t), f(s.mu), f(s.c_n), f(s.c_t);
    }
  };
  /// E* and G* of two bodies of the scene's material.
  static Real e_star(const Params& p) noexcept {
    return p.youngs_modulus / (2 * (1 - p.poisson_ratio * p.poisson_ratio));
  }
  static Real g_star(const Params& p) noexcept {
    return p.youngs_modulus / (4 * (2 - p.poisson_ratio) * (1 + p.poisson_ratio));
  }
  /// beta = ln e / sqrt(ln^2 e + pi^2) (<= 0; 0 for e = 1), with the deterministic det::log.
  static Real damping_ratio(Real e) noexcept {
    if (!(e < 1)) return 0;
    constexpr Real pi = 3.14159265358979323846;
    const Real l = det::log(e);
    return l / std::sqrt(l * l + pi * pi);
  }
  static Constants<Real> pair_constants(const Params& p, const ContactPair& q, bool viscous) noexcept {
    const Real es = e_star(p), gs = g_star(p), sr = std::sqrt(detail::effective_radius(q));
    Constants<Real> k{4.0 / 3.0 * es * sr, 8 * gs * sr, detail::min_of(q.a.mu, q.b.mu), 0, 0};
    if (viscous) {
      const Real f = -2 * std::sqrt(5.0 / 6.0) * damping_ratio(p.restitution);
      k.c_n = f * std::sqrt(2 * es * sr * q.m_eff);
      k.c_t = f * std::sqrt(8 * gs * sr * q.m_eff);
    }
    return k;
  }
  template <class T> static Springs<T> springs(const Constants<T>& k, const T& u_n) noexcept {
    const T s = vsqrt(vmax(u_n, T(0)));  // U_n^{1/2}
    return {k.k_n * u_n * s, k.k_t * s};
  }
  template <class T> static Dashpots<T> dashpots(const Constants<T>& k, const T& u_n) noexcept {
    const T q = vsqrt(vsqrt(vmax(u_n, T(0))));  // U_n^{1/4}
    return {k.c_n * q, k.c_t * q};
  }
  template <class T>
  static T elastic_energy(const Constants<T>&, const Springs<T>& s, const T& u_n, const Vec3<T>& fs) noexcept {
    return select(u_n > T(0), T(0.4) * s.f_n * u_n, T(0)) + detail::half_sq_over(dot(fs, fs), s.k_t);
  }
  static Stiffness stiffness(const Constants<Real>& k, Real u_n) noexcept {
    const Real s = std::sqrt(u_n > 0 ? u_n : Real(0));
    return {1.5 * k.k_n * s, k.k_t * s, 0};
  }
  /// The overlap assumed before contacts exist: 1 % of the radius (Hertz stiffness grows as
  /// sqrt(U_n); 1 % is the overlap of a stiff granular sample under ~10 MPa, so the estimate errs
  /// on the safe side for the pressures of a triaxial test).
  static constexpr Real kNominalOverlap = 0.01;
  static NominalStiffness nominal(const Params& p, const ContactBody&, Real radius, Real k_wall, int z) noexcept {
    const Real es = e_star(p), gs = g_star(p), u = kNominalOverlap * radius;
    const Real s_like = std::sqrt(0.5 * radius * u), s_wall = std::sqrt(radius * u);  // sqrt(R* U_n)
    const Real kn_like = 2 * es * s_like, kt_like = 8 * gs * s_like;
    const Real k_w = k_wall > 0 ? 2 * es * s_wall + 8 * gs * s_wall : Real(0);
    return {(kn_like + kt_like) * z + k_w, kt_like * z * radius * radius, kt_like};
  }
};

/// No rolling resistance: a scene without it never loads a spin for it and keeps no history for it.
struct NoRolling {
  static constexpr bool enabled = false;
  static constexpr const char* name = "none";
  struct Params {};
  template <class T> struct Constants {
    template <class S, class F> static constexpr void members(S&, F&&) {}
  };
  static Constants<Real> pair_constants(const Params&, const ContactPair&) noexcept { return {}; }
};

/// Rolling resistance, type C of Ai, Chen, Rotter & Ooi (2011), Powder Technology 206, 269-282: an
/// elastic-plastic spring-dashpot torque on the relative rolling (docs/model.md §4.15). With
/// omega_r = (w_B - w_A) - ((w_B - w_A).n) n the rolling part of the relative spin:
///   M_k <- M_k - k_r omega_r dt,  k_r = k_t R*^2 (LIGGGHTS' epsd2; k_t the shear spring's tangent
///   stiffness),  |M_k| <= M_m = mu_r R* F_n (full mobilisation: M_k scaled to M_m),
///   M_d = -C_r omega_r while |M_k| < M_m, else 0 (Ai et al.'s f = 0),  C_r = eta_r 2 sqrt(I_r k_r),
///   I_r = [1/(I_A + m_A R_A^2) + 1/(I_B + m_B R_B^2)]^-1 (a wall or a fixed ball: its term 0).
/// The torque M_k + M_d acts on B, its negative on A. M_k is history, carried into the new contact
/// plane as the shear force is. Energy: |M_k|^2 / (2 k_r) elastic, the plastic work
/// M_m (|M_trial| - M_m) / k_r as friction, the dashpot's -M_d.omega_r dt as viscous dissipation.
struct RollingResistance {
  static constexpr bool enabled = true;
  static constexpr const char* name = "ai_type_c";
  struct Params {
    Real mu_r = 0;     ///< rolling friction coefficient mu_r, >= 0 (0 = the NoRolling variant)
    Real eta_r = 0.3;  ///< rolling viscous damping ratio, in [0, 1] (Ai et al. use 0.3)
    bool operator==(const Params&) const = default;
    /// Checkpoint fields (core/archive.hpp).
    template <class V> void fields(V& v) { v("mu_r", mu_r), v("eta_r", eta_r); }
  };
  template <class T> struct Constants {
    T r_eff2;  ///< R*^2 [m^2] (k_r = k_t R*^2)
    T m_max;   ///< mu_r R* [m] (M_m = mu_r R* F_n)
    T c_r;     ///< 2 eta_r sqrt(I_r) [kg^1/2 m] (C_r = c_r sqrt(k_r))
    template <class S, class F> static constexpr void members(S& s, F&& f) { f(s.r_eff2), f(s.m_max), f(s.c_r); }
  };
  static Constants<Real> pair_constants(const Params& p, const ContactPair& q) noexcept {
    auto inv_roll = [](const ContactBody& s) {  // 1 / (I + m R^2) = (1/I)(1/m) / (1/m + R^2/I)
      if (!(s.inv_mass > 0 && s.inv_inertia > 0 && s.inv_radius > 0)) return Real(0);
      const Real r2 = 1 / (s.inv_radius * s.inv_radius);
      return s.inv_mass * s.inv_inertia / (s.inv_mass + r2 * s.inv_inertia);
    };
    const Real r_eff = detail::effective_radius(q), inv_i = inv_roll(q.a) + inv_roll(q.b);
    const Real i_r = inv_i > 0 ? 1 / inv_i : Real(0);
    return {r_eff * r_eff, p.mu_r * r_eff, 2 * p.eta_r * std::sqrt(i_r)};
  }
  /// The rolling torque on B of this step.
  template <class T> struct Torque {
    Vec3<T> m;                    ///< M_k + M_d [N m]
    T e_elastic, e_slip, e_visc;  ///< [J]
  };
  /// Updates the spring torque m_k (history, already in the current plane) from the rolling spin
  /// omega_r [rad/s], the shear spring's tangent stiffness k_t [N/m] and the elastic normal force f_n.
  /// Cost: ~35 flops, 2 sqrt.
  template <class T> static Torque<T> torque(const Constants<T>& k, const T& k_t, const T& f_n, const Vec3<T>& w_r,
                                             Vec3<T>& m_k, Real dt) noexcept {
    const T k_r = k_t * k.r_eff2;
    const T krdt = k_r * T(dt);
    m_k = Vec3<T>{m_k.x - krdt * w_r.x, m_k.y - krdt * w_r.y, m_k.z - krdt * w_r.z};
    const T m_max = k.m_max * vmax(f_n, T(0));
    const auto full = dot(m_k, m_k) > m_max * m_max;  // full mobilisation: no dashpot (f = 0)
    Torque<T> out;
    out.e_slip = coulomb_limit(m_k, m_max, k_r);
    const T c_r = select(full, T(0), k.c_r * vsqrt(k_r));
    const Vec3<T> d{c_r * w_r.x, c_r * w_r.y, c_r * w_r.z};  // -M_d
    out.m = Vec3<T>{m_k.x - d.x, m_k.y - d.y, m_k.z - d.z};
    out.e_visc = dot(d, w_r) * T(dt);
    out.e_elastic = detail::half_sq_over(dot(m_k, m_k), k_r);
    return out;
  }
};

/// A contact law: a model and a rolling resistance. The kernels and the compiled variants of the
/// step are templated on it; its constants are the model's followed by the rolling model's.
template <ContactModel Model, RollingModel Rolling = NoRolling> struct ContactLaw {
  using model_type = Model;
  using rolling_type = Rolling;
  static constexpr bool has_rolling = Rolling::enabled;
  struct Params {
    typename Model::Params model{};
    typename Rolling::Params rolling{};
  };
  template <class T> struct Constants {
    typename Model::template Constants<T> model;
    typename Rolling::template Constants<T> rolling;
    template <class S, class F> static constexpr void members(S& s, F&& f) {
      Model::template Constants<T>::members(s.model, f);
      Rolling::template Constants<T>::members(s.rolling, f);
    }
  };
  static constexpr std::size_t n_constants = count_members<Constants<Real>>();
  static_assert(n_constants <= kMaxContactConstants, "raise kMaxContactConstants");

  static Constants<Real> pair_constants(const Params& p, const ContactPair& q, bool viscous) noexcept {
    return {Model::pair_constants(p.model, q, viscous), Rolling::pair_constants(p.rolling, q)};
  }
  static Stiffness stiffness(const Constants<Real>& k, Real u_n) noexcept {
    Stiffness s = Model::stiffness(k.model, u_n);
    if constexpr (has_rolling) s.k_r = s.k_t * k.rolling.r_eff2;
    return s;
  }
  /// See NominalStiffness; rolling adds z k_t (R/2)^2 per like-ball contact.
  static NominalStiffness nominal(const Params& p, const ContactBody& ball, Real radius, Real k_wall, int z) noexcept {
    NominalStiffness s = Model::nominal(p.model, ball, radius, k_wall, z);
    if constexpr (has_rolling) s.k_rot += s.k_t_like * (0.25 * radius * radius) * z;
    return s;
  }
  template <class T> static Constants<T> load(const ConstantColumns& col, std::size_t c) noexcept {
    Constants<T> k;
    std::size_t q = 0;
    Constants<T>::members(k, [&](T& v) { v = kernels::load<T>(col[q++] + c); });
    return k;
  }
  static void store(const MutableConstantColumns& col, std::size_t c, const Constants<Real>& k) noexcept {
    std::size_t q = 0;
    Constants<Real>::members(k, [&](const Real& v) { col[q++][c] = v; });
  }
};

}  // namespace dem::kernels
