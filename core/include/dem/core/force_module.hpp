// Force modules: what adds forces to the particles beyond the contacts (the membrane's pressure and
// ring bonds, the bond store's parallel and contact bonds, an external load in a test), plugged into
// the step side by side in one declared order (ARCHITECTURE.md "Force modules").
#pragma once
#include <cstddef>
#include <cstdint>
#include <span>
#include "dem/core/particle_store.hpp"

namespace dem::core {

class Simulation;

/// The order in which the modules of a step run, written down once here. Ties (two modules of the
/// same order) run in the order they were added.
///   membrane:  pressure on the membrane balls and the ring bonds (it ASSIGNS its balls' applied
///              forces and moments, so it must come first; docs/model.md §4.9-4.12)
///   bonds:     parallel and contact bonds (adds; docs/model.md §4.4-4.6)
///   external:  loads applied by a test or a scenario (adds)
enum class ForceOrder : std::uint8_t { membrane = 0, bonds = 1, external = 2 };

/// A half-open range [begin, end) of store indices.
struct IndexRange {
  std::size_t begin = 0, end = 0;
  bool empty() const noexcept { return end <= begin; }
};

/// Internal forces of the modules (store-indexed): the part of the applied arrays whose work is
/// strain energy (bonds), kept out of work_body in the energy ledger. Only with track_energy.
struct InternalForces {
  std::span<Real> fx, fy, fz, tx, ty, tz;
};

/// A force module. The simulation calls, once per step from the stepping thread:
///  1. for every particle outside the modules' assigned ranges, sets the applied arrays
///     (ps.ax..atz) to zero;
///  2. compute() of each module in ForceOrder, each ADDING to the applied arrays (a module with an
///     assigned range writes its range in full instead; no other module may assign that range and
///     it must run before every module that adds);
///  3. with track_energy: zeroes the internal-force arrays and the ledger's elastic_bonds, then
///     book_energy() of each module in order (it adds its strain energy, releases and slip to the
///     ledger and its internal forces to `internal`).
/// add_stiffness() is called by Simulation::critical_timestep() in the same order.
/// A module registers itself (Simulation::add_force_module) and must be removed before it dies
/// (its destructor calls Simulation::remove_force_module); modules are not checkpoint state of the
/// simulation: each owner writes its own section and re-registers on restore.
class ForceModule {
 public:
  virtual ~ForceModule() = default;
  virtual ForceOrder order() const noexcept = 0;
  virtual const char* name() const noexcept = 0;
  /// The store indices whose applied forces and moments compute() assigns in full (empty: adds only).
  virtual IndexRange assigned_range() const noexcept { return {}; }
  virtual void compute(Simulation& sim) = 0;
  virtual void book_energy(Simulation& /*sim*/, const InternalForces& /*internal*/) {}
  /// Adds this module's per-particle translational [N/m] and rotational [N m/rad] stiffness (§4.7).
  virtual void add_stiffness(const Simulation& /*sim*/, std::span<Real> /*k_tr*/, std::span<Real> /*k_rot*/) const {}
};

}  // namespace dem::core
