// Bond storage and the compute_bonds phase: contact bonds (docs/model.md §4.4) and Potyondy & Cundall
// (2004) parallel bonds (§4.5), keyed by stable particle ids, with a breakage log and energy terms.
#pragma once
#include <cstdint>
#include <vector>
#include "dem/core/simulation.hpp"
#include "dem/kernels/bond_forces.hpp"

namespace dem::core {

using kernels::BondKind;
using kernels::BreakMode;

/// Parallel-bond material (§4.5), SI. R̄ = r_bar if > 0, else lambda_bar * min(R_A, R_B).
struct ParallelBondParams {
  Real r_bar = 1e-3;     ///< bond radius [m]
  Real lambda_bar = 0;   ///< radius multiplier (used when r_bar <= 0)
  Real k_n_bar = 0;      ///< normal stiffness per area [Pa/m]
  Real k_s_bar = 0;      ///< shear stiffness per area [Pa/m]
  Real sigma_c = 1e100;  ///< tensile strength [Pa] (the mean when strength_cov > 0)
  Real tau_c = 1e100;    ///< shear strength [Pa] (the mean when strength_cov > 0)
  /// Coefficient of variation of the strengths (docs/model.md §4.5, "strength scatter"): each bond's
  /// sigma_c and tau_c are scaled by one factor bond_strength_factor(id_a, id_b, strength_cov,
  /// strength_seed), so its cement is weaker or stronger in both modes alike. 0 = every bond the same.
  Real strength_cov = 0;
  std::uint64_t strength_seed = 0;  ///< seed of the factors (with the pair's ids: independent of order)
};

/// The strength factor of the bond between particles id_a and id_b: max(0.1, 1 + cov z), z an
/// approximately standard normal deviate (the Irwin-Hall sum of 12 uniforms minus 6: mean 0, variance
/// 1, |z| <= 6) drawn from a hash of (min id, max id, seed), so it depends on the pair only, never on
/// the order of installation or the thread count, and uses no libm (the same bits on every machine).
/// The floor 0.1 keeps a bond of the far tail from being born broken (at cov 0.25 it clips ~6 bonds in
/// 10^5; at cov 0.5 3.6 % of them). cov = 0 gives exactly 1.
Real bond_strength_factor(Index id_a, Index id_b, Real cov, std::uint64_t seed) noexcept;
/// Contact-bond strengths (§4.4), forces [N]. The membrane uses 1e100 (never breaks).
struct ContactBondStrength {
  Real f_n_c = 1e100;  ///< normal (tensile) strength [N]
  Real f_s_c = 1e100;  ///< shear strength [N]
};
/// Contact-bond springs [N/m] and the friction used after breakage. Negative = from the two balls
/// (series rule K = k_A k_B / (k_A + k_B), mu = min(mu_A, mu_B)), as for an ordinary contact.
struct ContactBondStiffness {
  Real k_n = -1, k_s = -1, mu = -1;
};

/// One entry of the breakage log.
struct BreakRecord {
  std::uint64_t step = 0;    ///< Simulation::step_count() of the step whose forces broke it
  Real x = 0, y = 0, z = 0;  ///< contact point x_c at breakage [m]
  BreakMode mode = BreakMode::none;
  std::size_t bond = 0;      ///< bond index (stable: bonds are never reordered)
  Index id_a = 0, id_b = 0;  ///< particle ids (A, B)
  Real energy = 0;           ///< strain energy released at breakage [J]
  /// Checkpoint fields (archive.hpp).
  template <class V> void fields(V& v) {
    v("step", step), v("x", x), v("y", y), v("z", z), v("mode:BreakMode", mode), v("bond", bond);
    v("id_a", id_a), v("id_b", id_b), v("energy", energy);
  }
};

// clang-format off
/// The per-bond Real arrays, declared once: X(name, meaning). The members, add, the kernel view
/// (BondView has members of the same names) and the checkpoint come from it.
#define DEM_BOND_REAL_FIELDS(X) \
  X(k_n, "normal stiffness (contact bond [N/m]; parallel bond k̄_n [Pa/m])") \
  X(k_s, "shear stiffness") \
  X(mu, "friction of the contact after breakage") \
  X(r_bar, "parallel bond radius [m]") \
  X(strength_n, "normal (tensile) strength") \
  X(strength_s, "shear strength") \
  X(fn_bar, "history: parallel bond normal force [N]") \
  X(fs_x, "history: shear force on j [N]") \
  X(fs_y, "") \
  X(fs_z, "") \
  X(mn_bar, "history: twisting moment on j [N m]") \
  X(ms_x, "history: bending moment on j [N m]") \
  X(ms_y, "") \
  X(ms_z, "") \
  X(n_x, "history: normal of the previous step") \
  X(n_y, "") \
  X(n_z, "") \
  X(f_x, "output: force on j [N]") \
  X(f_y, "") \
  X(f_z, "") \
  X(ti_x, "output: moment on i [N m]") \
  X(ti_y, "") \
  X(ti_z, "") \
  X(tj_x, "output: moment on j [N m]") \
  X(tj_y, "") \
  X(tj_z, "") \
  X(overlap, "output: U_n [m]") \
  X(e_elastic, "output: strain energy [J]") \
  X(e_slip, "output: friction dissipation of the step [J]")
// clang-format on

/// SoA bond list + per-particle bond resultants; a force module (ForceOrder::bonds). The first added
/// bond registers the store with the simulation (which switches has_applied_forces on); a
/// simulation with no bonds is untouched. Per step, compute() runs: re-index ids -> store indices
/// (after rebuilds/re-sorts), all bond forces (parallel, fixed blocks), all breakage checks
/// (parallel), all removals (serial, bond order), then a per-particle gather (CSR, fixed order) into
/// ps.ax/ay/az and ps.atx/aty/atz, which it ADDS to (the simulation zeroes them before its modules run;
/// force_module.hpp). With track_energy, book_energy() adds its strain energy, releases and slip to
/// the ledger and its resultants to the internal forces.
/// Lifetime: the store must outlive the stepping of its simulation; its destructor removes it (only
/// itself) from the simulation's modules.
/// Not thread-safe for mutation; compute() is called from the stepping thread.
class BondStore final : public ForceModule {
 public:
  explicit BondStore(Simulation& sim) : sim_(&sim) {}
  BondStore(const BondStore&) = delete;
  BondStore& operator=(const BondStore&) = delete;
  ~BondStore() override;

  /// Adds a contact bond between particles id_a (A) and id_b (B); the pair is removed from the
  /// neighbour list for good (the bond list owns it, also after breakage). Returns the bond index.
  std::size_t add_contact_bond(Index id_a, Index id_b, ContactBondStrength strength = {},
                               ContactBondStiffness stiffness = {});
  /// Adds a parallel bond (state zero: stress-free in the current configuration).
  std::size_t add_parallel_bond(Index id_a, Index id_b, const ParallelBondParams& params);
  /// Bonds every pair of particles of groups (group_a, group_b) (either order) whose gap
  /// d - R_A - R_B <= gap_tolerance, i.e. overlap >= -gap_tolerance, that has no bond yet. Bonds are
  /// added in ascending (min id, max id) order, A = lower id. Returns the number added.
  std::size_t install_parallel_bonds(std::uint8_t group_a, std::uint8_t group_b, Real gap_tolerance,
                                     const ParallelBondParams& params);

  /// The compute_bonds phase (the simulation calls it as a module; it adds to the applied arrays).
  void compute();
  /// Adds bond stiffness to per-particle k_tr/k_rot (§4.7); used by the timestep estimate.
  void add_stiffness(std::span<Real> k_tr, std::span<Real> k_rot) const;
  /// Registers the store with its simulation now (idempotent; push_bond calls it).
  void attach();

  // ForceModule
  ForceOrder order() const noexcept override { return ForceOrder::bonds; }
  const char* name() const noexcept override { return "bonds"; }
  void compute(Simulation&) override { compute(); }
  void book_energy(Simulation& sim, const InternalForces& internal) override;
  void add_stiffness(const Simulation&, std::span<Real> k_tr, std::span<Real> k_rot) const override {
    add_stiffness(k_tr, k_rot);
  }
  std::size_t grain_bonds = 512;  ///< fixed block size of the bond loops (results never depend on threads)

  std::size_t size() const noexcept { return id_a.size(); }
  std::size_t n_intact() const noexcept { return n_intact_; }
  std::size_t n_broken() const noexcept { return size() - n_intact_; }
  std::size_t n_intact(BondKind k) const noexcept { return n_intact_kind_[static_cast<int>(k)]; }
  const std::vector<BreakRecord>& breakage_log() const noexcept { return log_; }
  /// Strain energy of all bonds at the last compute() [J] (kept with SimParams::track_energy).
  Real elastic_energy() const noexcept { return elastic_; }

  // --- SoA bond components (public by design, like ParticleStore) ---
  std::vector<Index> id_a, id_b;  ///< stable particle ids
  std::vector<Index> i, j;        ///< current store indices (refreshed by compute())
  std::vector<BondKind> kind;
  std::vector<std::uint8_t> is_intact;
#define DEM_X(name, doc) std::vector<Real> name;
  DEM_BOND_REAL_FIELDS(DEM_X)
#undef DEM_X
  std::vector<BreakMode> mode;
  // per-particle (store index) bond resultants of the last compute()
  std::vector<Real> bfx, bfy, bfz, btx, bty, btz;

  kernels::BondView view();
  /// Calls f(name, array) for every DEM_BOND_REAL_FIELDS array, in declaration order.
  template <class Self, class F> static void for_each_real_field(Self& s, F&& f) {
#define DEM_X(name, doc) f(#name, s.name);
    DEM_BOND_REAL_FIELDS(DEM_X)
#undef DEM_X
  }

  /// Checkpoint state (bit-exact); load_state re-attaches the store to its simulation if it has bonds.
  /// Load the simulation's state first.
  void save_state(OutArchive& ar) const;
  void load_state(InArchive& ar);

 private:
  std::size_t push_bond(Index a, Index b, BondKind k);
  void reindex();
  friend struct StateFields;  // the checkpoint's fields (state.cpp)
  Simulation* sim_;
  bool attached_ = false, dirty_ = true;
  std::uint64_t indexed_rebuilds_ = ~std::uint64_t(0);
  std::size_t indexed_n_ = 0;
  std::vector<Index> adj_row_, adj_entry_;
  std::vector<std::uint64_t> keys_sorted_;  // id-pair keys of all bonds (sorted), for duplicate checks
  std::vector<BreakRecord> log_;
  std::size_t n_intact_ = 0;
  std::size_t n_intact_kind_[2] = {0, 0};
  Real elastic_ = 0, released_step_ = 0, slip_step_ = 0;  // energy terms of the last compute()
};

/// Free-function form of BondStore::install_parallel_bonds (docs/model.md §4.13 cementation step).
inline std::size_t install_parallel_bonds(BondStore& bonds, std::uint8_t group_a, std::uint8_t group_b,
                                          Real gap_tolerance, const ParallelBondParams& params) {
  return bonds.install_parallel_bonds(group_a, group_b, gap_tolerance, params);
}

const char* to_string(BreakMode m) noexcept;

}  // namespace dem::core
