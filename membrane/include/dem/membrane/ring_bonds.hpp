// The membrane's contact bonds on the ring array (docs/model.md §4.4, §4.11): a dedicated kernel that
// knows the topology, so it needs no bond list, no id -> index map and no CSR gather.
//
// Every ball b = row * cols + col of the membrane block (store index begin + b, constant: the block
// is non-sortable) owns three bond slots: east (row, col + 1), up_a and up_b (its two hexagonal
// neighbours in row + 1, RingGrid::up_neighbours order); the top row owns only its east slot. The
// state of slot s of ball b = row * cols + col lives at k = (row * 3 + s) * cols + col of the SoA
// arrays (slot_index; checkpoints keep the canonical order s * n_balls + b). A step runs, per fixed
// block of grain_rows rows (in parallel), row by row:
//   1. the row's slot forces (SIMD over contiguous columns: away from the wrap column the partner of
//      a slot is ball + a constant offset), with the breakage test, into a per-thread scratch of two
//      rows (this one and the one below) that stays in cache (only the state goes to the slot arrays),
//   2. breakage handling of the row's failures in (ball, slot) order,
//   3. the row's per-ball resultants (but for the block's first row): the ball's own three slots (as
//      A) plus the mirrored slots of its two down-neighbours and its west neighbour (as B), summed in
//      a fixed order and added straight to the applied arrays;
// then the breakage log and counters are merged serially in block order, and the first row of each
// block gathers the same way from small edge buffers (its own row, the block below's top row).
// Every ball sums the same terms in the same order wherever the block edges are: no atomics,
// bitwise identical for any thread count (and any grain_rows).
// The physics is BondStore's contact-bond law (kernels/bond_forces.hpp): K_n U_n with tension,
// incremental shear spring rotated with the pair (rotate_shear, or to first order: shear_rotation),
// no slip while intact,
// lever-arm moments of the shear force; after breakage a frictional contact (compression only,
// Coulomb slip at mu F_n, nothing while open), with the same breakage test and energy terms.
#pragma once
#include "dem/core/force_module.hpp"
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>
#include "dem/core/archive.hpp"
#include "dem/core/bond_store.hpp"
#include "dem/core/simulation.hpp"
#include "dem/membrane/params.hpp"
#include "dem/membrane/ring_grid.hpp"

namespace dem::membrane {

using dem::Index;
using dem::Real;

/// How RingBonds::compute() writes the applied arrays of the membrane balls: add to them, or assign.
struct RingApply {
  bool add_forces = true;   ///< ax/ay/az += resultant (else =)
  bool add_moments = true;  ///< atx/aty/atz += resultant (else =)
  /// Optional per-row base force (the membrane's pressure): called once per row, by the thread that
  /// gathers the row, to fill fx, fy, fz[0, cols) for its balls; their forces are then ASSIGNED
  /// base + resultant (add_forces is ignored). The base stays in that thread's cache instead of
  /// going through the applied arrays (0.6 MB less memory traffic per step on the reference
  /// membrane, and one parallel pass less). Must write only to its arguments and to row-owned state.
  void (*row_force)(void* user, std::size_t row, Real* fx, Real* fy, Real* fz) = nullptr;
  void* row_force_user = nullptr;
};

class RingBonds {
 public:
  enum Slot : std::uint8_t { east = 0, up_a = 1, up_b = 2 };
  static constexpr std::size_t kSlots = 3;

  using Apply = RingApply;

  RingBonds() = default;
  /// Bonds every ring-array neighbour pair of the rows x cols block at store indices
  /// [begin, begin + rows * cols). Springs by the series rule of the two balls, friction after
  /// breakage min(mu_A, mu_B) (the balls must share k_n, k_s, mu: the membrane's do); strengths [N].
  /// tension_ratio in (0, 1]: the normal spring while a bond is stretched is tension_ratio x K_n
  /// (1: the linear contact bond; < 1: the paper's "high compressive, low tensile stiffness" model
  /// of its Fig. 4b, a compiled kernel variant).
  void init(const core::Simulation& sim, std::size_t begin, const RingGrid& grid, Real strength_n, Real strength_s,
            Real tension_ratio = 1);

  /// One force evaluation (docs/model.md §4.4) from positions at t and velocities at t - dt/2; adds the
  /// per-ball resultants to the applied arrays (see Apply). With track_energy it also keeps the
  /// per-ball resultants (resultants(), for the internal-work bookkeeping) and the energy terms
  /// (elastic_energy(), released and slip of this step); it does not touch the ledger itself.
  void compute(core::Simulation& sim, Apply apply = {});
  /// Adds the intact (and closed broken) bonds' stiffness to per-particle k_tr/k_rot (§4.7).
  void add_stiffness(const core::Simulation& sim, std::span<Real> k_tr, std::span<Real> k_rot) const;
  /// With track_energy, after compute() (the membrane module's book_energy): adds the ring bonds'
  /// energy terms of this step to the ledger (elastic_bonds, released_bonds, dissipated_friction)
  /// and their resultants to the internal forces (store-indexed), so their work stays out of work_body.
  void book_energy(core::Simulation& sim, const core::InternalForces& internal);

  /// How the incremental shear force follows the pair's turn each step (a compiled kernel variant).
  /// exact: BondStore's rotate_shear (n_old -> n by Rodrigues, twist by sincos, magnitude kept);
  /// first_order: projection onto the new tangent plane plus the twist to first order, exact up to
  /// O(a^2) |F_s| per step for a turn a (~1e-5 rad per step in a triaxial test), i.e. the shear
  /// force magnitude decays by a relative sum a^2 / 2 over a run; cheaper (no n_old, no sqrt, no
  /// sincos). The speed against the error: README "Membrane bonds: first-order shear rotation"
  /// (bm_membrane BM_membrane_share/threads:T/first_order:0|1, and the test_ring_bonds case
  /// "first-order shear rotation" against the analytic error of a rigid rotation).
  using ShearRotation = membrane::ShearRotation;  // { exact, first_order } (params.hpp)
  ShearRotation shear_rotation = ShearRotation::exact;
  /// Latex bonds between rows (slots up_a, up_b), docs/model.md D14, a compiled kernel variant. Their
  /// rest length is sqrt(c^2 + interrow_dz[k]^2), c the balls' current horizontal separation along the
  /// ring (without the difference of their distances from the sample axis): they are at rest when
  /// rows k, k + 1 are interrow_dz[k] apart, whatever the ring's radius, so neither a bulge nor a
  /// contraction loads them and hoop relief acts on the in-row bonds alone, while a ball sinking
  /// radially out of its neighbours' surface stretches them. In compression
  /// (rows closer than interrow_dz) their normal stiffness is interrow_compression_ratio x K_n and
  /// their shear force is scaled by that ratio every step (0: slack, so the sleeve wrinkles like
  /// latex instead of standing as a column and carrying axial load). In tension they are the linear
  /// bond. false: the paper's linear contact bond with rest length bond_r_A + bond_r_B.
  bool latex_interrow = false;
  Real interrow_compression_ratio = 0;  ///< in [0, 1]
  /// In compression, keep the inter-row bonds' shear spring elastic (the stored shear force is kept,
  /// the increment is the full -K_s v_s dt) instead of scaling the stored shear force by
  /// interrow_compression_ratio every step (which leaves no shear spring for a ratio < 1).
  bool interrow_shear_elastic = false;
  /// With interrow_shear_elastic: the compressed inter-row bonds' shear stiffness / K_s, in (0, 1]
  /// (1: K_s). A softer spring still holds a ball against the pressure pushing it into a surface void
  /// of the sample (a displacement of p A / (ratio K_s)) while carrying less of the sample's shortening.
  Real interrow_shear_ratio = 1;
  /// state: rest spacing of rows k and k + 1 [m] (size rows - 1; the initial row pitch, grown by
  /// Membrane's axial relief, D14).
  std::vector<Real> interrow_dz;
  std::size_t grain_rows = 8;  ///< fixed block size in rows (results depend neither on threads nor on it)
  /// Also store every slot's U_n in `overlap` and its normal in n_x, n_y, n_z (for force(),
  /// lever_moment() and diagnostics; off: 1.5 MB less memory traffic per step, the kernel keeps
  /// them in its per-thread scratch).
  bool keep_overlap = false;

  const RingGrid& grid() const noexcept { return grid_; }
  std::size_t begin() const noexcept { return begin_; }
  std::size_t n_balls() const noexcept { return nb_; }
  /// Axial force carried by the sleeve across each gap between rows k and k + 1 [N] (size rows - 1,
  /// compression positive): the z-components of the forces on the upper balls of the bonds between
  /// the two rows (slots up_a, up_b of row k), from the current positions and the stored shear forces.
  std::vector<Real> axial_force_profile(const core::Simulation& sim) const;
  /// Number of bonds (slots that exist): rows * cols + 2 * (rows - 1) * cols.
  std::size_t size() const noexcept { return grid_.rows > 0 ? nb_ + 2 * (nb_ - grid_.cols) : 0; }
  std::size_t n_intact() const noexcept { return n_intact_; }
  std::size_t n_broken() const noexcept { return size() - n_intact_; }
  bool has_slot(std::size_t ball, std::size_t slot) const noexcept {
    return slot == east || ball / grid_.cols + 1 < grid_.rows;
  }
  /// Ball index (0-based in the block) of the partner B of slot `slot` of ball `ball` (A).
  std::size_t partner(std::size_t ball, std::size_t slot) const noexcept;
  /// SoA index of a slot.
  /// Row-major by slot: row r's east, up_a and up_b slots are three consecutive spans of cols, so a
  /// row's state is one contiguous run and the rows follow each other (one long sequential stream
  /// per component for the prefetchers, instead of three short ones per row).
  std::size_t slot_index(std::size_t ball, std::size_t slot) const noexcept {
    const std::size_t row = ball / grid_.cols;
    return (row * kSlots + slot) * grid_.cols + (ball - row * grid_.cols);
  }
  /// Force on B of a slot at the last compute() [N] (A receives the negative): K_n U_n n + F_s.
  /// Needs keep_overlap (else returns zero).
  kernels::Vec3<Real> force(std::size_t ball, std::size_t slot) const noexcept;
  /// n x F_s of a slot at the last compute() (needs keep_overlap, else zero): the moment on A is -l_A (n x F_s), on B
  /// -l_B (n x F_s), with l = R - U_n / 2.
  kernels::Vec3<Real> lever_moment(std::size_t ball, std::size_t slot) const noexcept;
  /// Breakage log (BreakRecord::bond = slot_index(ball, slot), id_a = ball's id, id_b = partner's).
  const std::vector<core::BreakRecord>& breakage_log() const noexcept { return log_; }
  /// Strain energy of all ring bonds at the last compute() [J] (kept only with track_energy).
  Real elastic_energy() const noexcept { return elastic_; }
  /// Strain energy released by breakage and friction dissipated (broken bonds) in the last compute() [J].
  Real released_last() const noexcept { return released_; }
  Real slip_last() const noexcept { return slip_; }
  Real k_n() const noexcept { return k_n_; }
  Real k_t() const noexcept { return k_t_; }  ///< normal spring in tension (= k_n unless tension_ratio < 1)
  Real k_s() const noexcept { return k_s_; }

  /// Per-ball bond resultants of the last compute() (ball-indexed; only kept with track_energy).
  struct Resultants {
    std::vector<Real> fx, fy, fz, tx, ty, tz;
  };
  const Resultants& resultants() const noexcept { return res_; }

  /// Checkpoint state (bit-exact): configuration (checked against the current block on load),
  /// shear springs, last normals, intact flags, counters, breakage log, last elastic energy.
  void save_state(core::OutArchive& ar) const;
  void load_state(core::InArchive& ar);

  // --- SoA slot state and outputs (public by design, like BondStore; index slot_index(ball, slot)) ---
  std::vector<Real> fs_x, fs_y, fs_z;  ///< state: shear force on B [N]
  /// output: normal A -> B of the last compute() (with keep_overlap). Not state: the kernel rotates
  /// F_s from the normal at the previous positions x - v dt (equal to the last step's normal up to
  /// round-off; every ball, fixed or free, moved by v dt), which saves 2 x 0.9 MB of memory traffic
  /// per step on the reference membrane.
  std::vector<Real> n_x, n_y, n_z;
  std::vector<std::uint8_t> is_intact;  ///< state: 1 intact, 0 broken (a frictional contact now)
  /// state: the bond radius of each ball (0-based in the block) [m]: a bond's rest length is
  /// bond_r_A + bond_r_B (U_n = bond_r_A + bond_r_B - d), and its lever arms bond_r - U_n / 2. init()
  /// sets it to the balls' radii; hoop relief in rest-length mode (docs/model.md D14) grows it and
  /// leaves the contact radius with the sample alone.
  std::vector<Real> bond_r;
  std::vector<Real> overlap;  ///< output: U_n [m] of the last compute() (with keep_overlap)

 private:
  template <bool Rotation, bool Energy, bool Tension, bool FirstOrder, bool Cut>
  void compute_impl(core::Simulation& sim, Apply apply);
  template <bool Rotation, bool Energy, bool Tension, bool FirstOrder, bool Cut>
  void block_pass(core::Simulation& sim, std::size_t blk, Apply apply);
  template <bool Rotation, bool Energy> void edge_pass(core::Simulation& sim, std::size_t blk, Apply apply);
  std::size_t n_blocks() const noexcept { return (grid_.rows + grain_rows - 1) / grain_rows; }

  friend struct RingBondsFields;  // the checkpoint's fields (ring_bonds.cpp)
  RingGrid grid_{};
  std::size_t begin_ = 0, nb_ = 0;
  Real k_n_ = 0, k_t_ = 0, k_s_ = 0, mu_ = 0, strength_n_ = 1e100, strength_s_ = 1e100;
  std::size_t n_intact_ = 0;
  std::vector<core::BreakRecord> log_;
  Real elastic_ = 0, released_ = 0, slip_ = 0;
  // scratch (not state)
  std::vector<std::uint8_t> mode_;                          // per slot: BreakMode found by this step's test
  std::vector<std::vector<core::BreakRecord>> blk_broken_;  // per row block, merged in block order
  std::vector<Real> row_el_, row_slip_, row_released_;      // per row energy partials, summed in row order
  std::vector<Real> edge_;  // per block: F and n x F_s of its first row (3 slots) and top row (3 slots)
  Resultants res_;
};

}  // namespace dem::membrane
