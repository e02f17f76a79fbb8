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

/// The per-particle Real arrays, declared once: X(name, padding value, meaning). Padding lanes are
/// inert: unit radius/density/mass keep divisions finite, free_t = free_r = 0 so they never move.
// clang-format off
#define DEM_PARTICLE_REAL_FIELDS(X) \
  X(x, 0, "centre [m]") \
  X(y, 0, "") \
  X(z, 0, "") \
  X(vx, 0, "velocity (mid-step) [m/s]") \
  X(vy, 0, "") \
  X(vz, 0, "") \
  X(wx, 0, "spin (mid-step) [rad/s]") \
  X(wy, 0, "") \
  X(wz, 0, "") \
  X(fx, 0, "resultant force of the last step [N]") \
  X(fy, 0, "") \
  X(fz, 0, "") \
  X(tx, 0, "resultant moment of the last step [N m]") \
  X(ty, 0, "") \
  X(tz, 0, "") \
  X(ax, 0, "applied external force (membrane, bonds) [N]") \
  X(ay, 0, "") \
  X(az, 0, "") \
  X(atx, 0, "applied external moment (bonds) [N m]") \
  X(aty, 0, "") \
  X(atz, 0, "") \
  X(rot_x, 0, "accumulated rotation vector [rad]") \
  X(rot_y, 0, "") \
  X(rot_z, 0, "") \
  X(radius, 1, "[m]") \
  X(density, 1, "[kg/m^3]") \
  X(mass, 1, "[kg]") \
  X(inv_mass, 1, "[1/kg]") \
  X(inv_inertia, 1, "[1/(kg m^2)]") \
  X(k_n, 0, "ball normal stiffness [N/m]") \
  X(k_s, 0, "ball shear stiffness [N/m]") \
  X(mu, 0, "friction coefficient") \
  X(free_t, 0, "1 free, 0 fixed translation") \
  X(free_r, 0, "1 free, 0 fixed rotation") \
  X(x0, 0, "position at the last neighbour rebuild [m]") \
  X(y0, 0, "") \
  X(z0, 0, "")
/// The per-particle tags (unpadded): X(type, name, meaning).
#define DEM_PARTICLE_TAG_FIELDS(X) \
  X(Index, id, "stable id (creation order)") \
  X(std::uint8_t, group, "user group (0 sample, 1 membrane)") \
  X(std::uint8_t, flags, "ParticleFlag bits") \
  X(std::uint16_t, material, "material index")
// clang-format on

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
  // Declared once (DEM_PARTICLE_FIELDS below): the members, resize with the padding value, the re-pad
  // of add_block, apply_permutation and the checkpoint all come from that list (for_each_field).
#define DEM_X(name, fill, doc) AlignedVector<Real> name;
  DEM_PARTICLE_REAL_FIELDS(DEM_X)
#undef DEM_X
#define DEM_X(type, name, doc) std::vector<type> name;
  DEM_PARTICLE_TAG_FIELDS(DEM_X)
#undef DEM_X

  /// Calls f(name, array, padding value) for every Real array, in declaration order.
  template <class Self, class F> static void for_each_real_field(Self& s, F&& f) {
#define DEM_X(name, fill, doc) f(#name, s.name, Real(fill));
    DEM_PARTICLE_REAL_FIELDS(DEM_X)
#undef DEM_X
  }
  /// Calls f(name, array) for every per-particle tag array (unpadded, size() elements).
  template <class Self, class F> static void for_each_tag_field(Self& s, F&& f) {
#define DEM_X(type, name, doc) f(#name, s.name);
    DEM_PARTICLE_TAG_FIELDS(DEM_X)
#undef DEM_X
  }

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
