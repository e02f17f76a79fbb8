// The DEM engine: particles, walls, contacts and the time loop (docs/model.md §4.1-4.7).
// step() runs named phases in a fixed order: rebuild_neighbors (when the skin is used up),
// compute_contacts, compute_wall_contacts, gather_forces, integrate, move_walls, account_energy.
#pragma once
#include <array>
#include <cstdint>
#include <limits>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>
#include "dem/core/archive.hpp"
#include "dem/core/contact_laws.hpp"
#include "dem/core/contact_store.hpp"
#include "dem/core/force_module.hpp"
#include "dem/core/particle_store.hpp"

namespace dem::core {

/// Engine settings, SI. Chosen once at set-up; `configure()` turns the feature switches into a
/// compiled kernel variant (a scene pays only for the physics it uses).
struct SimParams {
  Real dt = 1e-7;                        ///< timestep [s], > 0
  Real skin = 1e-4;                      ///< Verlet skin [m], >= 0; rebuild when max displacement > skin/2
  std::array<Real, 3> gravity{0, 0, 0};  ///< [m/s^2]
  Real local_damping = 0.7;              ///< PFC local damping alpha in [0, 1)
  /// Damping frame (docs/model.md D13): local damping acts against v_z - (damping_vz0 + damping_dvz_dz z),
  /// the axial velocity field imposed by moving platens, and against v_x - damping_dvr_dr x,
  /// v_y - damping_dvr_dr y, a uniform radial expansion about the z axis (the sleeve's); all 0
  /// (default) = absolute velocity (PFC).
  Real damping_vz0 = 0, damping_dvz_dz = 0, damping_dvr_dr = 0;
  bool has_rotation = true;         ///< integrate spins and contact moments
  bool has_viscous = false;         ///< the contact law's dashpots (§4.3; Hertz-Mindlin: §4.14, from its restitution)
  Real beta_n = 0, beta_s = 0;      ///< linear law: dashpot fractions of critical damping, in [0, 1)
  bool viscous_no_tension = false;  ///< clip spring + dashpot normal force at 0
  /// The contact law of ball-ball and ball-wall contacts (contact_laws.hpp; docs/model.md §4.1,
  /// §4.14). linear: the balls' and walls' k_n, k_s with beta_n, beta_s; hertz_mindlin: the one
  /// material below for every ball and wall, its dashpots (has_viscous) from the restitution.
  ContactLawKind contact_law = ContactLawKind::linear;
  kernels::HertzMindlin::Params hertz_mindlin{};  ///< E [Pa], nu, restitution e (hertz_mindlin)
  /// Rolling resistance (§4.15) when rolling.mu_r > 0 (a compiled variant; needs has_rotation).
  kernels::RollingResistance::Params rolling{};
  bool has_rolling() const noexcept { return rolling.mu_r > 0; }
  bool has_applied_forces = false;    ///< add the store's applied force/moment arrays (ax.., atx..)
  bool track_energy = false;          ///< keep the energy ledger (costs a few reductions per step)
  int sort_every_rebuilds = 4;        ///< spatial re-sort of sortable blocks every k rebuilds (0 = never)
  bool check_timestep = true;         ///< throw if dt exceeds the critical estimate (§4.7)
  int timestep_check_interval = 100;  ///< steps between timestep checks
  std::size_t grain_pairs = 4096;     ///< fixed block sizes (results never depend on thread count)
  std::size_t grain_particles = 1024;
  /// Checkpoint fields (archive.hpp): a new member needs its line here.
  template <class V> void fields(V& v) {
    v("dt", dt), v("skin", skin), v("gravity", gravity), v("local_damping", local_damping);
    v("damping_vz0", damping_vz0), v("damping_dvz_dz", damping_dvz_dz), v("damping_dvr_dr", damping_dvr_dr);
    v("has_rotation", has_rotation);
    v("has_viscous", has_viscous), v("beta_n", beta_n), v("beta_s", beta_s),
        v("viscous_no_tension", viscous_no_tension);
    v("contact_law:ContactLawKind", contact_law), v("hertz_mindlin", hertz_mindlin), v("rolling", rolling);
    v("has_applied_forces", has_applied_forces), v("track_energy", track_energy);
    v("sort_every_rebuilds", sort_every_rebuilds), v("check_timestep", check_timestep);
    v("timestep_check_interval", timestep_check_interval), v("grain_pairs", grain_pairs);
    v("grain_particles", grain_particles);
  }
};

/// Energy ledger [J]. total() is conserved by construction up to the integrator's O(dt^2) error.
struct EnergyLedger {
  Real kinetic = 0;              ///< translational + rotational, at t
  Real elastic = 0;              ///< contact springs, at t
  Real dissipated_friction = 0;  ///< accumulated Coulomb slip losses
  Real dissipated_damping = 0;   ///< accumulated local-damping losses
  Real dissipated_viscous = 0;   ///< accumulated dashpot losses
  Real work_walls = 0;           ///< accumulated work done by walls on the particles
  Real work_body = 0;            ///< accumulated work of gravity and external applied forces/moments
  Real elastic_bonds = 0;        ///< strain energy of the springs owned by the bond list, at t (BondStore)
  Real released_bonds = 0;       ///< accumulated strain energy removed instantly by bond breakage
  Real total() const noexcept {
    return kinetic + elastic + elastic_bonds + released_bonds + dissipated_friction + dissipated_damping +
           dissipated_viscous - work_walls - work_body;
  }
  /// Checkpoint fields (archive.hpp).
  template <class V> void fields(V& v) {
    v("kinetic", kinetic), v("elastic", elastic), v("dissipated_friction", dissipated_friction);
    v("dissipated_damping", dissipated_damping), v("dissipated_viscous", dissipated_viscous);
    v("work_walls", work_walls), v("work_body", work_body), v("elastic_bonds", elastic_bonds);
    v("released_bonds", released_bonds);
  }
};

/// Properties of a rigid wall beyond its geometry.
struct WallProps {
  std::string name;
  Real k_n = 0, k_s = 0, mu = 0;       ///< wall stiffness [N/m] (series rule with the ball), friction
  Real moved = 0;                      ///< distance moved since the last neighbour rebuild [m]
  std::array<Real, 3> force{0, 0, 0};  ///< total force exerted on the wall by the balls [N]
  int n_contacts = 0;                  ///< active contacts at the last step
  Real sum_k_n = 0;                    ///< sum of the active contacts' normal tangent stiffness (servo gain, §4.9)
  /// Checkpoint fields (archive.hpp).
  template <class V> void fields(V& v) {
    v("name", name), v("k_n", k_n), v("k_s", k_s), v("mu", mu), v("moved", moved);
    v("force_x", force[0]), v("force_y", force[1]), v("force_z", force[2]);
    v("n_contacts", n_contacts), v("sum_k_n", sum_k_n);
  }
};

/// Numerical trouble detected by the engine (timestep above the stability limit, NaN, ...).
class NumericalError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Simulation {
 public:
  explicit Simulation(SimParams params = {});

  ParticleStore& particles() noexcept { return particles_; }
  const ParticleStore& particles() const noexcept { return particles_; }
  const SimParams& params() const noexcept { return params_; }
  /// Validates and applies new parameters, re-selecting the compiled kernel variant (InvalidInput).
  void set_params(const SimParams& p);
  void set_timestep(Real dt);
  /// Sets the damping frame v_ref = (dvr_dr x, dvr_dr y, vz0 + dvz_dz z) (SimParams::damping_vz0,
  /// damping_dvz_dz, damping_dvr_dr); all finite. Cheap: call it every step from a stage that moves the
  /// platens.
  void set_damping_frame(Real vz0, Real dvz_dz, Real dvr_dr = 0);

  /// Adds particles as one block (see ParticleStore::add_block); returns its index range.
  Block add_particles(std::span<const ParticleSpec> specs, bool is_sortable = true);
  /// Forbids neighbour-list pairs between groups a and b (e.g. membrane-membrane, bonded by topology).
  void exclude_group_pair(std::uint8_t a, std::uint8_t b);
  /// Forbids neighbour-list pairs of individual particles, given by stable ids as keys
  /// (min(id_a, id_b) << 32) | max(id_a, id_b), any order, duplicates allowed (merged here). Used by
  /// contact bonds, which own their pair for life. Costs nothing for particles without an exclusion;
  /// the others pay one binary search per candidate pair at rebuild.
  void exclude_pairs(std::span<const std::uint64_t> id_pair_keys);
  static std::uint64_t id_pair_key(Index id_a, Index id_b) noexcept {
    return (static_cast<std::uint64_t>(id_a < id_b ? id_a : id_b) << 32) | (id_a < id_b ? id_b : id_a);
  }

  // --- walls (geometry as in kernels::WallGeom; normals are normalised here) ---
  std::size_t add_plane(std::array<Real, 3> point, std::array<Real, 3> normal, Real k_n, Real k_s, Real mu,
                        std::string name = "plane");
  std::size_t add_disc(std::array<Real, 3> centre, std::array<Real, 3> normal, Real radius, Real k_n, Real k_s, Real mu,
                       std::string name = "disc");
  std::size_t add_cylinder(std::array<Real, 3> point, std::array<Real, 3> axis, Real radius, Real k_n, Real k_s,
                           Real mu, std::string name = "cylinder");
  /// Outer surface of a cylinder (platen skirt, rigid core), covering axial heights [0, length]
  /// from `point` along `axis` (length <= 0: infinite). Balls outside it are pushed outward.
  std::size_t add_cylinder_outer(std::array<Real, 3> point, std::array<Real, 3> axis, Real radius, Real length,
                                 Real k_n, Real k_s, Real mu, std::string name = "outer cylinder");
  void set_wall_velocity(std::size_t w, std::array<Real, 3> v);
  void set_wall_radius(std::size_t w, Real radius);
  /// New stiffness and friction of a wall (its contacts take them at the next rebuild, requested here).
  void set_wall_material(std::size_t w, Real k_n, Real k_s, Real mu);
  /// A disc seen as an infinite plane by the balls of particle group `group` (-1: by none): the platen
  /// sealed to the membrane, so that sample spheres cannot pass its face plane outside the rim.
  void set_wall_plane_group(std::size_t w, int group);
  void remove_wall(std::size_t w);  ///< disables it (keeps indices stable)
  std::size_t n_walls() const noexcept { return walls_.size(); }
  const kernels::WallGeom& wall(std::size_t w) const { return walls_.at(w); }
  const WallProps& wall_props(std::size_t w) const { return wall_props_.at(w); }

  /// Advances n steps.
  void run(std::uint64_t n_steps);
  void step();
  /// Forces a neighbour rebuild before the next force evaluation.
  void request_rebuild() noexcept { needs_rebuild_ = true; }

  /// PFC-style critical timestep from the current contacts (§4.7): min over balls of
  /// min(sqrt(m / k_tr), sqrt(I / k_rot)). +inf if no ball has a contact.
  Real critical_timestep() const;
  /// A set-up estimate before contacts exist: every ball assumed to have `coordination` contacts
  /// with a like ball (series K = k/2) and one with the stiffest wall.
  Real nominal_timestep(int coordination = 6) const;

  std::uint64_t step_count() const noexcept { return step_; }
  Real time() const noexcept { return time_; }
  const EnergyLedger& energy() const noexcept { return ledger_; }
  const PairList& pairs() const noexcept { return pairs_; }
  const WallContactList& wall_contacts() const noexcept { return wall_contacts_; }
  std::uint64_t n_rebuilds() const noexcept { return n_rebuilds_; }
  /// Number of touching ball-ball pairs (U_n >= 0) at the last force evaluation.
  std::size_t count_contacts() const;
  /// Largest overlap / min radius over all contacts at the last step (health monitor).
  Real max_relative_overlap() const;

  /// Limits of the numerical health check (docs/model.md §7; issue 5 "numerical health checks").
  struct HealthLimits {
    Real max_overlap_ratio = 0.5;  ///< overlap / min radius of a contact
    /// Largest distance a particle may move in one step, as a fraction of its radius: beyond it the
    /// contacts are no longer resolved in time (a kinetic blow-up). A resolution limit, not a speed:
    /// a membrane ball pushed into a void by 12 MPa at real density reaches 13 m/s (0.2 % of its
    /// radius per step), which an absolute 10 m/s limit called a blow-up (docs/model.md §7 case 4).
    Real max_step_fraction = 0.1;
    std::array<Real, 3> lo{-1e30, -1e30, -1e30}, hi{1e30, 1e30, 1e30};  ///< domain box [m]
  };
  /// Checks NaN/Inf in positions, velocities and forces, overlap above the limit, a speed that moves
  /// a particle more than max_step_fraction of its radius per step, and particles outside the domain. Throws
  /// NumericalError naming the step, the particle id and the quantity for the first violation found (in store order);
  /// returns normally otherwise.
  void check_health(const HealthLimits& lim) const;

  /// Force modules (force_module.hpp): the membrane, the bond store, external loads. Each runs every
  /// step after the contacts and before the gather, in ForceOrder (ties: in the order added); adding
  /// one switches has_applied_forces on. add: idempotent; throws InvalidInput if its assigned range
  /// overlaps another module's, or if a module that assigns would run after one that adds.
  void add_force_module(ForceModule& m);
  /// Removes the module if present (no-op otherwise).
  void remove_force_module(const ForceModule& m) noexcept;
  std::span<ForceModule* const> force_modules() const noexcept { return modules_; }

  /// Mutable ledger for force modules that own energy terms (called from a force hook).
  EnergyLedger& energy_ledger() noexcept { return ledger_; }

  /// Wall time of each phase of step() [s], summed over the steps taken while phase timing was on
  /// (bench/roofline; issue 18 item 2). Timing only: not state, not checkpointed; off by default (the
  /// cost when off is one branch per phase).
  struct PhaseTimes {
    double rebuild = 0;    ///< neighbour list rebuild (when the skin is used up)
    double contacts = 0;   ///< ball-ball contact forces
    double walls = 0;      ///< ball-wall contact forces
    double modules = 0;    ///< force modules (bonds, membrane, external loads)
    double gather = 0;     ///< per-ball resultants from the pair and wall lists
    double sums = 0;       ///< wall resultants, wall work, contact energy sums
    double integrate = 0;  ///< velocity Verlet with local damping, wall motion, rebuild test
    std::uint64_t steps = 0;
    double total() const noexcept { return rebuild + contacts + walls + modules + gather + sums + integrate; }
  };
  void set_phase_timing(bool on) noexcept { time_phases_ = on; }
  const PhaseTimes& phase_times() const noexcept { return phase_times_; }
  void reset_phase_times() noexcept { phase_times_ = {}; }

  /// Checkpoint state: parameters, particles, walls, contact lists and histories, counters, ledger,
  /// bit-exact, so stepping a restored simulation reproduces the original bit for bit. Force modules
  /// are not state: load_state removes them all, and their owners (BondStore, Membrane) re-register
  /// on their own restore.
  void save_state(OutArchive& ar) const;
  void load_state(InArchive& ar);

 private:
  using StepFn = void (*)(Simulation&);
  template <class Law, class Features> friend void step_variant(Simulation&);
  template <class Law, class Features> friend void step_phases(Simulation&);
  void select_variant();
  void rebuild_neighbors();
  void sort_particles(std::vector<std::uint32_t>& cell_of);
  void build_pair_list(const std::vector<Index>& cell_start, const std::vector<Index>& cell_items,
                       const std::vector<std::uint32_t>& cell_of, std::array<int, 3> dims);
  void build_wall_list();
  void set_pair_constants();
  void reshape_contact_lists();
  void check_timestep();

  friend struct StateFields;  // the checkpoint's fields (state.cpp)
  SimParams params_;
  ParticleStore particles_;
  std::vector<kernels::WallGeom> walls_;
  std::vector<WallProps> wall_props_;
  std::vector<bool> wall_enabled_;
  PairList pairs_;
  WallContactList wall_contacts_;
  std::vector<HistoryRecord> pair_history_, wall_history_;
  std::array<std::uint16_t, 256> exclude_{};      // bit b of exclude_[a]: no pairs between groups a, b (a, b < 16)
  std::vector<std::uint64_t> excluded_pairs_;     // sorted id-pair keys (exclude_pairs)
  std::vector<std::uint8_t> has_pair_exclusion_;  // by particle id: 1 if it appears in excluded_pairs_
  EnergyLedger ledger_;
  StepFn step_fn_ = nullptr;
  std::vector<ForceModule*> modules_;          // in ForceOrder
  std::array<std::vector<Real>, 6> internal_;  // the modules' internal forces (track_energy only)
  void run_force_modules();
  static constexpr std::size_t kMaxAssigningModules = 8;
  bool needs_rebuild_ = true;
  bool time_phases_ = false;
  PhaseTimes phase_times_;
  std::uint64_t step_ = 0, n_rebuilds_ = 0;
  Real time_ = 0;
  Real max_disp2_ = 0;
};

}  // namespace dem::core
