// Benchmark scenes, built once per process outside every timed loop.
//
//  * peer scene: the scene the LAMMPS, LIGGGHTS and Yade runs of the README's benchmark table used, as closely as our
//    contact model allows: 15,000 spheres, d uniform in [2.5, 3.75] mm, density 2650, in a 60 x 60 mm
//    box (floor + 4 side planes, no top), kn = ks = 1e6 N/m per contact (series rule: 2e6 per ball and
//    per wall), mu = 0.5, dt = 1e-6 s, skin 0.3 mm, gravity 1000 m/s^2 downwards.
//  * mixed scene: 10,000 spheres with d uniform in [2, 4] mm mixed with 5,000 spheres of 1.33 mm
//    (membrane-like size ratio) in a rigid cylinder (R = 35 mm) on a disc platen, same materials,
//    dt = 4e-7 s (the 1.33 mm spheres put the engine's critical estimate at ~4.7e-7 s), timed with
//    PFC-like local damping 0.7.
//
// Preparation (untimed, like the peers): a loose seeded lattice (dem::core lattice builders) with small
// random initial velocities settles frictionless under gravity, first with normal dashpots only
// (like the LAMMPS preparation), then quenched with local damping 0.7 until the kinetic energy is
// small. The settled packing (x, y, z, r per sphere) is cached in the build tree (DEM_BENCH_CACHE_DIR,
// default build/bench; env DEM_BENCH_CACHE_DIR overrides, DEM_BENCH_REGEN=1 forces a re-settle) so
// later runs skip the settling; a key over all preparation parameters invalidates stale files. The
// timed scene is then a fresh Simulation on that packing (zero velocities, no shear history) with
// friction switched on and the timed-phase damping, followed by an untimed warm-up of 2000 steps (as
// LAMMPS/LIGGGHTS). The engine's timestep check is off in all phases; the builders print the
// engine's critical-timestep estimate instead and warn if dt exceeds it.
#pragma once
#include <cstdint>
#include <memory>
#include <string>
#include <vector>
#include "dem/core/simulation.hpp"

namespace dem::bench {

using dem::Real;

/// Damping of the timed phase.
enum class Damping {
  viscous,  ///< LAMMPS/LIGGGHTS-like: no local damping; normal dashpot beta_n = 0.47, beta_s = 0
  local,    ///< Yade-like: local damping 0.2, no dashpots
  pfc,      ///< PFC-like: local damping 0.7 (the engine default), no dashpots
};
const char* to_string(Damping d) noexcept;

/// A settled packing: sphere centres and radii [m], in the settling run's store order.
struct Packing {
  std::vector<Real> x, y, z, r;
  std::uint64_t settle_steps = 0;  ///< steps of the settling run that produced it
  double settle_seconds = 0;       ///< wall time of that settling run [s]
  bool from_cache = false;         ///< loaded from the cache file rather than settled now
  std::string path;                ///< cache file
  std::size_t size() const noexcept { return x.size(); }
};

/// A ready-to-time scene. The Simulation is shared by all benchmarks of the process (they keep
/// stepping it); micro benchmarks copy what they mutate.
struct Scene {
  std::string name;
  std::unique_ptr<core::Simulation> sim;
  Packing packing;  ///< packing the scene was made from (positions are not kept current)
  std::uint64_t warmup_steps = 0;
  double warmup_seconds = 0;
};

/// Peer scene with the given timed-phase damping (viscous or local). Built on first use.
Scene& peer_scene(Damping d);

/// The peer scene's timed-phase Simulation on a given packing (not warmed up): the peer materials
/// (density 2650, kn = ks = 1e6 N/m per contact, mu = 0.5 on balls and walls), the 60 x 60 mm box
/// (floor + 4 side planes), gravity, dt = 1e-6 s, skin 0.3 mm, the given damping, zero velocities.
/// peer_scene() uses it on the cached settled packing; bench/peers/peer_run on the LAMMPS packing.
std::unique_ptr<core::Simulation> make_peer_simulation(const Packing& pk, Damping d);

/// The peer scene's constants that outside drivers (bench/peers/peer_run) check their input against.
struct PeerSceneFacts {
  Real density, k_contact, mu, gravity, dt, skin, box, beta_n, d_min, d_max;
  std::uint64_t warmup_steps;
};
PeerSceneFacts peer_scene_facts() noexcept;
/// Bidisperse scene (PFC-like local damping 0.7). Built on first use.
Scene& mixed_scene();

/// Contacts with overlap > 0 (the peers' definition), ball-ball and ball-wall, at the last step.
struct ContactCounts {
  std::size_t ball_ball = 0, ball_wall = 0, pairs = 0, wall_entries = 0;
};
ContactCounts count_contacts(const core::Simulation& sim);

/// Translational + rotational kinetic energy from the (mid-step) velocities [J].
Real kinetic_energy(const core::ParticleStore& ps);

}  // namespace dem::bench
