// SIMD plumbing: the Real type, the batch type of the build's widest ISA, and math helpers that
// serve scalar code (Real) and xsimd batches with the same expression (LAMMPS-style T templates).
#pragma once
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>
#include <xsimd/xsimd.hpp>
#include "dem/kernels/detmath.hpp"

namespace dem {

using Real = double;
using Index = std::uint32_t;

namespace kernels {

#if defined(DEM_SIMD_SCALAR)
/// DEM_SIMD=scalar: no SIMD batches; every kernel's SIMD path runs with T = Real, one lane.
struct ScalarArch {
  static constexpr const char* name() noexcept { return "scalar"; }
};
using Arch = ScalarArch;
using RealBatch = Real;
inline constexpr std::size_t kBatch = 1;
#else
/// The widest ISA this translation unit was compiled for (DEM_SIMD; native = the build machine's).
using Arch = xsimd::default_arch;
using RealBatch = xsimd::batch<Real, Arch>;
inline constexpr std::size_t kBatch = RealBatch::size;
#endif

/// The virtual lane count of every reduction and every lane-blocked loop, whatever the ISA: a
/// reduction keeps kLanes partial sums (element i in lane i % kLanes; an ISA of width W holds them
/// in kLanes / W batches, the scalar build in kLanes scalars) and combines them in one fixed tree
/// (lane_tree_sum). Results therefore do not depend on the SIMD width (docs/determinism.md).
inline constexpr std::size_t kLanes = 8;
static_assert(kLanes % kBatch == 0, "the SIMD width must divide the virtual lane count");
/// Batches of the build's width per virtual lane block.
inline constexpr std::size_t kSubBatches = kLanes / kBatch;

/// The name of the compiled ISA, and its width ("avx512 x8", "scalar x1").
inline const char* simd_arch_name() noexcept { return Arch::name(); }

/// Tag selecting the scalar path of a kernel (used by tests to compare lanes, and for tails).
struct ScalarTag {};
/// Tag selecting the SIMD path of a kernel.
struct SimdTag {};

template <class T> struct is_batch : std::false_type {};
template <class T, class A> struct is_batch<xsimd::batch<T, A>> : std::true_type {};

// --- helpers that work for T = Real and T = RealBatch -------------------------------------------
template <class T> struct Mask { using type = bool; };
template <class A> struct Mask<xsimd::batch<Real, A>> { using type = xsimd::batch_bool<Real, A>; };
template <class T> using mask_t = typename Mask<T>::type;

inline Real select(bool c, Real a, Real b) noexcept { return c ? a : b; }
template <class A> inline xsimd::batch<Real, A> select(const xsimd::batch_bool<Real, A>& c,
                                                       const xsimd::batch<Real, A>& a,
                                                       const xsimd::batch<Real, A>& b) noexcept {
  return xsimd::select(c, a, b);
}
inline Real vsqrt(Real a) noexcept { return std::sqrt(a); }
template <class A> inline xsimd::batch<Real, A> vsqrt(const xsimd::batch<Real, A>& a) noexcept {
  return xsimd::sqrt(a);
}
inline Real vabs(Real a) noexcept { return std::fabs(a); }
template <class A> inline xsimd::batch<Real, A> vabs(const xsimd::batch<Real, A>& a) noexcept { return xsimd::abs(a); }
inline Real vmax(Real a, Real b) noexcept { return a > b ? a : b; }
template <class A>
inline xsimd::batch<Real, A> vmax(const xsimd::batch<Real, A>& a, const xsimd::batch<Real, A>& b) noexcept {
  return xsimd::max(a, b);
}
inline Real vmin(Real a, Real b) noexcept { return a < b ? a : b; }
template <class A>
inline xsimd::batch<Real, A> vmin(const xsimd::batch<Real, A>& a, const xsimd::batch<Real, A>& b) noexcept {
  return xsimd::min(a, b);
}
namespace detail {
/// Taylor polynomials of sin and cos, exact to double precision for |a| <= 0.03 (the next term is
/// below 1e-24 relative). Contact twist angles per step are ~1e-4, so this is the common path.
/// Multiplications by the reciprocal factorial ratios, not divisions: the compiler may not turn
/// a / 6.0 into a * (1 / 6.0) (not exact), and eight vector divisions cost more than the rest of a
/// bond's arithmetic. Within 2 ulp of std::sin / std::cos (test_simd_scalar).
template <class T> inline void sincos_small(const T& a, T& s, T& c) noexcept {
  const T a2 = a * a;
  s = a * (T(1) - a2 * T(1.0 / 6) * (T(1) - a2 * T(1.0 / 20) * (T(1) - a2 * T(1.0 / 42) * (T(1) - a2 * T(1.0 / 72)))));
  c = T(1) - a2 * T(0.5) * (T(1) - a2 * T(1.0 / 12) * (T(1) - a2 * T(1.0 / 30) * (T(1) - a2 * T(1.0 / 56))));
}
inline constexpr Real kSmallAngle = 0.03;
}  // namespace detail
/// sin and cos of a contact or bond twist angle. The common small-angle path is the polynomial
/// above; larger angles take det::sincos (kernels/detmath.hpp), lane by lane in the SIMD path, so
/// that every lane equals the scalar result bit for bit and no libm call enters the trajectory.
inline void vsincos(Real a, Real& s, Real& c) noexcept {
  if (std::fabs(a) <= detail::kSmallAngle) return detail::sincos_small(a, s, c);
  det::sincos(a, s, c);
}
template <class A>
inline void vsincos(const xsimd::batch<Real, A>& a, xsimd::batch<Real, A>& s, xsimd::batch<Real, A>& c) noexcept {
  using B = xsimd::batch<Real, A>;
  detail::sincos_small(a, s, c);
  const auto large = xsimd::abs(a) > B(detail::kSmallAngle);
  if (xsimd::any(large)) [[unlikely]] {  // rare: those lanes through the scalar full-range path
    alignas(64) Real al[B::size], sl[B::size], cl[B::size];
    a.store_aligned(al), s.store_aligned(sl), c.store_aligned(cl);
    for (std::size_t l = 0; l < B::size; ++l) vsincos(al[l], sl[l], cl[l]);
    s = B::load_aligned(sl), c = B::load_aligned(cl);
  }
}
/// -a by flipping the sign bit, zeros included: xsimd's AVX-512 negation is 0 - a, which gives +0
/// for +0 where the scalar -a (and xsimd's SSE/AVX negation) gives -0.
inline Real vneg(Real a) noexcept { return -a; }
template <class A> inline xsimd::batch<Real, A> vneg(const xsimd::batch<Real, A>& a) noexcept {
  return xsimd::bitwise_xor(a, xsimd::batch<Real, A>(Real(-0.0)));
}
/// True if the condition holds in every lane (T = Real: the condition itself).
inline bool all_lanes(bool m) noexcept { return m; }
template <class A> inline bool all_lanes(const xsimd::batch_bool<Real, A>& m) noexcept { return xsimd::all(m); }
/// sign(v) with sign(0) = 0, as PFC's local damping uses it.
inline Real vsign(Real v) noexcept { return v > 0 ? Real(1) : (v < 0 ? Real(-1) : Real(0)); }
template <class A> inline xsimd::batch<Real, A> vsign(const xsimd::batch<Real, A>& v) noexcept {
  using B = xsimd::batch<Real, A>;
  return xsimd::select(v > B(0), B(1), xsimd::select(v < B(0), B(-1), B(0)));
}

// --- loads and stores -----------------------------------------------------------------------------
template <class T> inline T load(const Real* p) noexcept {
  if constexpr (is_batch<T>::value) return T::load_unaligned(p);
  else return *p;
}
template <class T> inline void store(Real* p, const T& v) noexcept {
  if constexpr (is_batch<T>::value) v.store_unaligned(p);
  else *p = v;
}
/// Lane indices for gathers, loaded once per lane block and reused for every field: on AVX-512
/// and AVX2 the 32-bit indices go straight into the hardware gather (vpgatherdpd); elsewhere they
/// are widened for xsimd's generic gather. For a scalar, the index itself.
template <class T, class Enable = void> struct LaneIndex { using type = Index; };
template <class A> struct LaneIndex<xsimd::batch<Real, A>> { using type = xsimd::batch<std::int64_t, A>; };
// Wrappers keep the vector types' alignment attributes out of template arguments.
#if !defined(DEM_SIMD_SCALAR) && XSIMD_WITH_AVX512F
#define DEM_HAS_INDEX8 1
struct Index8 {
  __m256i v;
};
#elif !defined(DEM_SIMD_SCALAR) && XSIMD_WITH_AVX2
#define DEM_HAS_INDEX4 1
struct Index4 {
  __m128i v;
};
#endif
#if defined(DEM_HAS_INDEX8)
template <> struct LaneIndex<xsimd::batch<Real, Arch>, std::enable_if_t<std::is_base_of_v<xsimd::avx512f, Arch>>> {
  using type = Index8;
};
#elif defined(DEM_HAS_INDEX4)
template <> struct LaneIndex<xsimd::batch<Real, Arch>, std::enable_if_t<std::is_base_of_v<xsimd::avx2, Arch>>> {
  using type = Index4;
};
#endif
template <class T> inline typename LaneIndex<T>::type load_index(const Index* idx) noexcept {
  using IT = typename LaneIndex<T>::type;
  if constexpr (!is_batch<T>::value) {
    return *idx;
#if defined(DEM_HAS_INDEX8)
  } else if constexpr (std::is_same_v<IT, Index8>) {
    return Index8{_mm256_loadu_si256(reinterpret_cast<const __m256i*>(idx))};
#elif defined(DEM_HAS_INDEX4)
  } else if constexpr (std::is_same_v<IT, Index4>) {
    return Index4{_mm_loadu_si128(reinterpret_cast<const __m128i*>(idx))};
#endif
  } else {
    alignas(64) std::int64_t wide[T::size];
    for (std::size_t l = 0; l < T::size; ++l) wide[l] = static_cast<std::int64_t>(idx[l]);
    return IT::load_aligned(wide);
  }
}
/// Gather p[lanes] with precomputed lane indices (one instruction per field on AVX-512 / AVX2).
template <class T> inline T gather(const Real* p, const typename LaneIndex<T>::type& idx) noexcept {
  using IT = typename LaneIndex<T>::type;
  static_assert(sizeof(IT) > 0);
  if constexpr (!is_batch<T>::value) {
    return p[idx];
#if defined(DEM_HAS_INDEX8)
  } else if constexpr (std::is_same_v<IT, Index8>) {
    return T(_mm512_i32gather_pd(idx.v, p, 8));
#elif defined(DEM_HAS_INDEX4)
  } else if constexpr (std::is_same_v<IT, Index4>) {
    return T(_mm256_i32gather_pd(p, idx.v, 8));
#endif
  } else {
    return T::gather(p, idx);
  }
}

// --- width-independent reductions ------------------------------------------------------------
/// Lanes of T: its batch size, 1 for Real.
template <class T> inline constexpr std::size_t lanes_of = 1;
template <class A> inline constexpr std::size_t lanes_of<xsimd::batch<Real, A>> = xsimd::batch<Real, A>::size;

/// The one combining tree of the kLanes virtual lanes: fold the upper half onto the lower half,
/// three times, ((0+4)+(2+6))+((1+5)+(3+7)) (the order in which an 8-wide register is reduced by
/// halving, e.g. xsimd's AVX-512 hadd; every width emulates it).
inline Real lane_tree_sum(const Real* l) noexcept {
  static_assert(kLanes == 8, "lane_tree_sum is written for 8 virtual lanes");
  return ((l[0] + l[4]) + (l[2] + l[6])) + ((l[1] + l[5]) + (l[3] + l[7]));
}

/// kLanes partial sums held in kLanes / W values of T (T = a batch of width W, or Real for the
/// scalar path, W = 1): lane block q holds lanes [q W, q W + W). Element i of a lane-blocked loop
/// (blocks of kLanes from a multiple of kLanes) goes to lane i % kLanes, so for every T the same
/// elements meet in the same lane in the same order, and sum() combines the lanes in the same tree.
template <class T> struct LaneSums {
  static constexpr std::size_t kWidth = lanes_of<T>;
  static constexpr std::size_t kParts = kLanes / kWidth;
  static_assert(kLanes % kWidth == 0, "the width must divide the virtual lane count");
  T part[kParts];
  LaneSums() noexcept {
    for (auto& p : part) p = T(0);
  }
  Real sum() const noexcept {
    alignas(64) Real l[kLanes];
    for (std::size_t q = 0; q < kParts; ++q) {
      if constexpr (is_batch<T>::value) part[q].store_aligned(l + q * kWidth);
      else l[q] = part[q];
    }
    return lane_tree_sum(l);
  }
};
/// The maximum over lanes (exact: max is associative, so any order gives the same result).
template <class T> inline Real lane_max(const T& v) noexcept {
  if constexpr (is_batch<T>::value) {
    alignas(64) Real l[T::size];
    v.store_aligned(l);
    Real m = l[0];
    for (std::size_t q = 1; q < T::size; ++q) m = l[q] > m ? l[q] : m;
    return m;
  } else {
    return v;
  }
}
template <class T> inline Real lane_min(const T& v) noexcept {
  if constexpr (is_batch<T>::value) {
    alignas(64) Real l[T::size];
    v.store_aligned(l);
    Real m = l[0];
    for (std::size_t q = 1; q < T::size; ++q) m = l[q] < m ? l[q] : m;
    return m;
  } else {
    return v;
  }
}
/// True if the condition holds in any lane.
inline bool any_lane(bool m) noexcept { return m; }
template <class A> inline bool any_lane(const xsimd::batch_bool<Real, A>& m) noexcept { return xsimd::any(m); }

/// Minimal 3-vector over T for contact maths (SIMD-friendly, no Eigen in hot loops).
template <class T> struct Vec3 { T x, y, z; };
template <class T> inline Vec3<T> operator+(const Vec3<T>& a, const Vec3<T>& b) {
  return {a.x + b.x, a.y + b.y, a.z + b.z};
}
template <class T> inline Vec3<T> operator-(const Vec3<T>& a, const Vec3<T>& b) {
  return {a.x - b.x, a.y - b.y, a.z - b.z};
}
template <class T> inline Vec3<T> operator*(const T& s, const Vec3<T>& a) { return {s * a.x, s * a.y, s * a.z}; }
template <class T> inline T dot(const Vec3<T>& a, const Vec3<T>& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
template <class T> inline Vec3<T> cross(const Vec3<T>& a, const Vec3<T>& b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}

}  // namespace kernels
}  // namespace dem
