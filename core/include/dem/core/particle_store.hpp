// Structure-of-arrays particle storage with stable ids, blocks and spatial re-sorting.
#pragma once
#include <cstdint>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>
#include <xsimd/xsimd.hpp>
#include "dem/kernels/simd.hpp"

namespace dem::core {

using dem::Index;
using dem::Real;
class OutArchive;
class InArchive;
template <class T> using AlignedVector = std::vector<T, xsimd::aligned_allocator<T, 64>>;

/// Per-particle flags (bit set).
enum ParticleFlag : std::uint8_t {
  kFixedTranslation = 1u << 0,  ///< velocity is prescribed (kept), forces do not move it
  kFixedRotation = 1u << 1,     ///< spin is prescribed (kept)
};

/// Material and shape of a new particle. SI units.
struct ParticleSpec {
  Real x = 0, y = 0, z = 0;  ///< centre [m]
  Real radius = 0;           ///< [m], > 0
  Real density = 0;          ///< [kg/m^3], > 0 (mass = density * 4/3 pi r^3)
  Real k_n = 0, k_s = 0;     ///< ball normal / shear stiffness [N/m] (PFC series rule per contact)
  Real mu = 0;               ///< friction coefficient (contact uses the min of the two)
  std::uint8_t group = 0;    ///< user group (e.g. 0 sample, 1 membrane), for exclusions and output
  std::uint8_t flags = 0;    ///< ParticleFlag bits
  std::uint16_t material = 0;
};

/// A contiguous range of the store. Sortable blocks are re-sorted spatially at neighbour rebuilds;
/// a non-sortable block (the membrane's row-major ring array) keeps its order.
struct Block {
  std::size_t begin = 0, end = 0;
  bool is_sortable = true;
  /// Checkpoint fields (archive.hpp).
  template <class V> void fields(V& v) { v("begin", begin), v("end", end), v("is_sortable", is_sortable); }
};

/// Thrown on API misuse (bad radius, mass, NaN, ...). The message names the particle and quantity.
class InvalidInput : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// SoA buffers, padded to a multiple of the SIMD batch width (padding lanes hold inert values).
/// Not thread-safe for mutation; kernels read/write disjoint ranges through raw pointers.
class ParticleStore {
 public:
  /// Appends a block of particles; returns the index range. Validates every spec (InvalidInput).
  Block add_block(std::span<const ParticleSpec> specs, bool is_sortable = true);

  std::size_t size() const noexcept { return n_; }
  std::size_t padded_size() const noexcept { return x.size(); }
  const std::vector<Block>& blocks() const noexcept { return blocks_; }

  /// Index of the particle with stable id `id` (ids are assigned 0, 1, ... in creation order).
  Index index_of(Index pid) const noexcept { return index_of_id_[pid]; }

  /// Reorders all per-particle arrays: new index k holds the particle previously at perm[k].
  void apply_permutation(std::span<const Index> perm);

  /// Changes a particle's radius at constant density; momentum and angular momentum are kept.
  void set_radius_keep_momentum(std::size_t i, Real r_new);
  /// Recomputes mass-derived arrays of particle i from radius and density.
  void update_mass(std::size_t i);

  /// Checkpoint state: every array and the block/id tables, bit-exact (core/src/state.cpp).
  void save_state(OutArchive& ar) const;
  void load_state(InArchive& ar);

  // --- SoA components (public spans by design: kernels take views of them) ---
  AlignedVector<Real> x, y, z, vx, vy, vz, wx, wy, wz;
  AlignedVector<Real> fx, fy, fz, tx, ty, tz;  // resultant force / moment of the last step
  AlignedVector<Real> ax, ay, az;              // applied external force (membrane, bonds) [N]
  AlignedVector<Real> atx, aty, atz;           // applied external moment (bonds) [N m]
  AlignedVector<Real> rot_x, rot_y, rot_z;     // accumulated rotation vector [rad]
  AlignedVector<Real> radius, density, mass, inv_mass, inv_inertia;
  AlignedVector<Real> k_n, k_s, mu;
  AlignedVector<Real> free_t, free_r;  // 1 free, 0 fixed (from flags)
  AlignedVector<Real> x0, y0, z0;      // positions at the last neighbour rebuild
  std::vector<Index> id;
  std::vector<std::uint8_t> group, flags;
  std::vector<std::uint16_t> material;

 private:
  void resize_padded(std::size_t n);
  std::size_t n_ = 0;
  friend struct StateFields;  // the checkpoint's fields (state.cpp)
  std::vector<Block> blocks_;
  std::vector<Index> index_of_id_;
};

/// Throws InvalidInput naming particle `i` and the bad quantity if spec is not valid.
void validate_spec(const ParticleSpec& s, std::size_t i);

}  // namespace dem::core
