// The flexible membrane of bonded spheres (de Bono et al. 2012; docs/model.md §4.11-4.12): a
// rows x cols hexagonal ring array stored as one contiguous, non-sortable block of the particle
// store (index = begin + row * cols + col), with row-wise confining pressure, its vertical
// component, hoop-tension relief, sample volume, platen skirts and health monitors.
#pragma once
#include "dem/core/force_module.hpp"
#include <span>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>
#include "dem/core/bond_store.hpp"
#include "dem/core/simulation.hpp"
#include "dem/membrane/params.hpp"
#include "dem/membrane/ring_bonds.hpp"
#include "dem/membrane/ring_grid.hpp"
#include "dem/membrane/row_reductions.hpp"

namespace dem::membrane {

using core::Simulation;
using dem::Index;

/// Where the membrane goes: the sample's outer radius and the current platen walls.
struct MembraneGeometry {
  Real r_sample = 0.025;                      ///< R0 [m]
  Real d_min = 0.002;                         ///< smallest sample diameter [m]
  std::size_t bottom_wall = 0, top_wall = 1;  ///< Simulation wall indices of the platen discs
  /// Checkpoint fields (core/archive.hpp).
  template <class V> void fields(V& v) {
    v("r_sample", r_sample), v("d_min", d_min), v("bottom_wall", bottom_wall), v("top_wall", top_wall);
  }
};

/// Per-row state of the last update (contiguous per row).
struct RowState {
  RowGeom geom;
  Real area_inner = 0, perimeter_inner = 0;
  Real z_lo = 0, z_hi = 0, thickness = 0;  ///< clipped band (volume, vertical pressure)
  Real load_thickness = 0;  ///< band the radial pressure acts on: = thickness, or the whole band with load_overhang
  Real f_h = 0, f_z = 0;    ///< row totals applied this step [N]
  std::uint64_t last_growth_step = 0;
  int n_growth = 0;
  bool uses_fallback = false;
  /// Checkpoint fields (core/archive.hpp).
  template <class V> void fields(V& v) {
    v("geom", geom), v("area_inner", area_inner), v("perimeter_inner", perimeter_inner), v("z_lo", z_lo);
    v("z_hi", z_hi), v("thickness", thickness), v("load_thickness", load_thickness), v("f_h", f_h), v("f_z", f_z);
    v("last_growth_step", last_growth_step), v("n_growth", n_growth), v("uses_fallback", uses_fallback);
  }
};

/// A health-monitor finding (docs/model.md §7 case 5; the paper's Fig. 4 failure modes).
struct MonitorEvent {
  enum Kind : std::uint8_t { penetration, radial_scatter, gap, self_intersection } kind;
  std::uint64_t step = 0;
  std::size_t row = 0;
  Index particle_id = 0;  ///< the sample sphere (penetration) or membrane ball (gap) concerned
  Real value = 0;         ///< the measured quantity [m]
  Real limit = 0;         ///< the threshold it exceeded [m]
  std::string describe() const;
};

class Membrane final : public core::ForceModule {
 public:
  /// Generates the membrane around the sample (tangent to r_sample), adds its balls to the store
  /// as a non-sortable block of group `group`, bonds the ring-array neighbours with contact bonds
  /// (its own RingBonds kernel, not `bonds`), excludes membrane-membrane pairs from the neighbour
  /// search, fixes the end rings, adds the platen skirts and registers itself as the simulation's
  /// first force module (ForceOrder::membrane: pressure and ring bonds; the bond store, a module of
  /// its own, runs after it). `bonds` is the simulation's bond store (kept for the call sites and
  /// restore(); the membrane does not drive it).
  Membrane(Simulation& sim, core::BondStore& bonds, const MembraneGeometry& geom, const MembraneParams& params,
           std::uint8_t group = 1);
  Membrane(const Membrane&) = delete;
  Membrane& operator=(const Membrane&) = delete;
  ~Membrane() override;

  // ForceModule: it assigns its balls' applied forces and moments (pressure + ring-bond resultant,
  // row by row), adds the ring bonds' stiffness and books their energy.
  core::ForceOrder order() const noexcept override { return core::ForceOrder::membrane; }
  const char* name() const noexcept override { return "membrane"; }
  core::IndexRange assigned_range() const noexcept override { return {begin_, begin_ + grid_.size()}; }
  void compute(Simulation& sim) override;
  void book_energy(Simulation& sim, const core::InternalForces& internal) override;
  void add_stiffness(const Simulation& sim, std::span<Real> k_tr, std::span<Real> k_rot) const override;

  void set_pressure(Real p);  ///< confining pressure [Pa], >= 0
  Real pressure() const noexcept { return p_; }

  /// The per-step phase (called by compute()): row reductions, bands, pressure forces,
  /// end-ring and skirt kinematics, hoop relief. Public for tests and benchmarks. It ASSIGNS the
  /// membrane balls' applied forces ax/ay/az (pressure; the ring bonds then add theirs). With
  /// ball_forces = false it leaves them to ring_bonds().compute(sim, fused_ring_apply()), which
  /// assigns pressure + bond resultant row by row (what compute() does: bitwise the same sums).
  void update(bool ball_forces = true);
  /// The RingApply of the fused path: row_force = this membrane's per-row pressure forces.
  RingApply fused_ring_apply() noexcept;
  /// Row reductions and bands only (no forces).
  void update_geometry();

  /// Volume enclosed between the platens, sum over loaded rows of A_k t_k [m^3].
  Real volume(AreaConvention c) const;
  /// Mean cross-section V / H between the platens [m^2] (docs/model.md §4.12, D5).
  Real mean_area(AreaConvention c) const;
  /// The part of volume(c) between the heights z0 < z1: each loaded row's band [z_lo, z_hi] clipped
  /// to [z0, z1] times the row's area [m^3] (a slab of the sample, for its mean stress).
  Real volume_between(Real z0, Real z1, AreaConvention c) const;
  /// The part of lateral_area() between the heights z0 < z1 (bands clipped as in volume_between) [m^2].
  Real lateral_area_between(Real z0, Real z1) const;
  /// The inner (sample-side) lateral surface between the platens, projected on the radial
  /// direction: sum over loaded rows of 2 pi r_k t_k with r_k = sqrt(A_inner,k / pi), the radius of
  /// the row's inner cross-section [m^2]. A uniform radial traction s on the sample carries a total
  /// radial force s x this area (any bulge profile: the radial projection of a surface of revolution
  /// is 2 pi r dz per dz).
  Real lateral_area() const;

  /// Runs the monitors now and returns new findings (does not stop anything: the caller decides).
  std::vector<MonitorEvent> check_health();
  /// The penetration monitor's measure, now: the largest depth of a touching sample sphere's centre
  /// beyond a membrane ball's local sheet plane (on the sample side, between the platens), over the
  /// ball's radius; about -(1 + r_s / r_m) for a healthy sleeve, 0 for a ball level with a sphere
  /// centre in a surface void; the monitor stops the run above penetration_depth_limit (-inf: no
  /// membrane-sample contact).
  Real max_penetration_depth() const;
  /// The same measure per row: the largest over the row's balls (-inf where none is tested).
  std::vector<Real> row_penetration_depths() const;
  /// The in-row hoop tension of a row as hoop relief's force trigger sees it [N, tension +]: the
  /// in-row bonds' stiffness (K_t when stretched) times the row's mean gap (RowGeom::mean_gap).
  Real row_hoop_tension(std::size_t row) const;
  /// The radial pressure force of a row's band [N] (its share of p over the band; 0 for a row with no band).
  Real row_pressure_force(std::size_t row) const noexcept { return rows_[row].f_h; }
  /// The sleeve's mean radial strain rate about the z axis now [1/s]: the least-squares e_r of
  /// v_r = e_r r over the balls between the platen faces, sum (x v_x + y v_y) / sum (x^2 + y^2)
  /// (serial, in ball order; 0 with no ball there). The damping frame affine_radial (D13) uses it.
  Real radial_strain_rate() const;
  /// Calls fn(c, mb, sb) for every touching pair c of the pair list (overlap >= 0) between a membrane
  /// ball mb and a particle sb that is not one, in pair-list order (so sums over it are the same bits
  /// on any ISA and thread count): the membrane-sample contacts that the monitors and the history's
  /// sigma_3 and axial balance are taken from.
  template <class Fn> void for_each_sample_contact(Fn&& fn) const {
    const auto& pl = sim_->pairs();
    const std::size_t m0 = begin_, m1 = begin_ + grid_.size();
    for (std::size_t c = 0; c < pl.size(); ++c) {
      if (pl.overlap[c] < 0) continue;
      const std::size_t a = pl.i[c], b = pl.j[c];
      const bool a_mem = a >= m0 && a < m1, b_mem = b >= m0 && b < m1;
      if (a_mem != b_mem) fn(c, a_mem ? a : b, a_mem ? b : a);
    }
  }

  const RingGrid& grid() const noexcept { return grid_; }
  std::size_t begin() const noexcept { return begin_; }
  std::size_t n_balls() const noexcept { return grid_.size(); }
  const std::vector<RowState>& rows() const noexcept { return rows_; }
  const MembraneParams& params() const noexcept { return prm_; }
  Real ball_radius0() const noexcept { return r_m_; }
  Real centre_radius() const noexcept { return r_c_; }
  Real z_bottom() const;  ///< current bottom platen face [m]
  Real z_top() const;     ///< current top platen face [m]
  std::size_t n_growth_events() const noexcept { return n_growth_total_; }
  /// Wall time of the membrane's own work (update + ring bonds) in compute(), summed over this
  /// process's steps [s] (timing only: not state, not checkpointed).
  double own_seconds() const noexcept { return own_seconds_; }
  void add_own_seconds(double s) noexcept { own_seconds_ += s; }
  std::size_t skirt_wall(int which) const noexcept { return skirt_[which]; }
  /// The membrane's contact bonds (ring-array kernel; checkpoint state: ring_bonds().save_state).
  const RingBonds& ring_bonds() const noexcept { return ring_; }
  RingBonds& ring_bonds() noexcept { return ring_; }

  /// Checkpoint state (bit-exact): geometry, parameters, row states, pressure, counters
  /// (membrane/src/membrane_state.cpp).
  void save_state(core::OutArchive& ar) const;
  /// Re-creates a membrane from a checkpoint inside a simulation and bond store already restored from
  /// the same checkpoint: adds no particles, bonds or walls; registers the module again.
  static std::unique_ptr<Membrane> restore(Simulation& sim, core::BondStore& bonds, core::InArchive& ar);

  /// MembraneParams::interrow_shear_hoop_relief, run by update() before every force evaluation:
  /// takes each gap's mean hoop tension off the shear springs of its bonds between rows. Path:
  /// kernels::SimdTag (update's) or kernels::ScalarTag (every column on the scalar path: the same
  /// bits, the tests' reference).
  template <class Path = kernels::SimdTag> void relieve_interrow_shear_hoop();

 private:
  /// sheet depth of sample ball sb at membrane ball mb [m] (see max_penetration_depth); -inf when not tested
  Real sheet_depth(std::size_t mb, std::size_t sb) const;
  explicit Membrane(Simulation& sim) : sim_(&sim) {}  // restore()
  void attach();
  void apply_forces();
  /// Pressure forces of one row's balls into ax, ay, az[0, cols) (also sets the row's f_h, f_z).
  void row_ball_forces(std::size_t row, Real* ax, Real* ay, Real* az);
  static void row_force_hook(void* user, std::size_t row, Real* fx, Real* fy, Real* fz);
  void relieve_hoop_tension();
  Real area_at(Real z, AreaConvention c, std::size_t hint) const;
  /// Sum over the loaded rows of per_height(row) x the row band's length inside [z0, z1].
  template <class F> Real sum_over_bands(Real z0, Real z1, F per_height) const;

  Simulation* sim_;
  friend struct StateFields;  // the checkpoint's fields (membrane_state.cpp)
  MembraneGeometry geom_;
  MembraneParams prm_;
  RingGrid grid_;
  std::size_t begin_ = 0;
  Real r_m_ = 0, r_c_ = 0, dz_ = 0;
  Real p_ = 0;
  std::vector<RowState> rows_;
  std::size_t skirt_[2] = {0, 0};
  Real skirt_offset_[2] = {0, 0};
  std::size_t n_growth_total_ = 0;
  double own_seconds_ = 0;
  /// relieve_interrow_shear_hoop's per-block scratch (4 x 2 cols per block of 8 gaps): sized on the
  /// first call, then reused, so that the step allocates nothing; not state.
  std::vector<Real> shear_scratch_;
  RingBonds ring_;
};

}  // namespace dem::membrane
