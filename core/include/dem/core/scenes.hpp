// Ready-made scenes shared by the demo, tests and benchmarks (configuration only, no physics).
#pragma once
#include <cstdint>
#include <functional>
#include "dem/core/simulation.hpp"

namespace dem::core {

/// Spheres with diameters uniform in [d_min, d_max] on a loose cubic lattice (spacing d_max * gap)
/// inside the box [lo, hi]; at most n spheres. Seeded, thread-independent.
std::vector<ParticleSpec> lattice_spheres(std::size_t n, Real d_min, Real d_max, std::array<Real, 3> lo,
                                          std::array<Real, 3> hi, Real gap, std::uint64_t seed,
                                          const ParticleSpec& material);

/// Same, restricted to a cylinder of radius r_cyl about the z axis (centres at r <= r_cyl - d_max/2).
/// jitter < 0: each point moved by +-2.5 % of the spacing in x and y; jitter >= 0: by up to +-jitter [m]
/// in x, y and z (uniform, seeded), the cylinder's admissible radius shrunk by sqrt(2) jitter.
std::vector<ParticleSpec> lattice_spheres_in_cylinder(std::size_t n, Real d_min, Real d_max, Real r_cyl, Real z_lo,
                                                      Real z_hi, Real gap, std::uint64_t seed,
                                                      const ParticleSpec& material, Real jitter = -1);

/// A cylindrical sample between two platen discs inside a rigid cylinder (docs/model.md §4.13 stage 1).
struct CylinderSampleSpec {
  std::size_t n_particles = 1000;
  Real d_min = 0.002, d_max = 0.004;  ///< diameters uniform by number [m]
  Real radius = 0.025;                ///< cylinder / sample radius R0 [m]
  Real porosity = 0.4;                ///< target porosity used to size the initial height
  Real density = 2650, k_n = 1e7, k_s = 1e7, mu = 0.5;
  Real mu_generation = 0.1;                        ///< friction while packing (docs/model.md §4.13: 0.1)
  Real wall_k = 1e8;                               ///< platen and cylinder stiffness [N/m], frictionless
  Real target_stress = 5e4;                        ///< isotropic consolidation stress [Pa]
  std::uint64_t max_consolidation_steps = 300000;  ///< cap on the servo stage (a loose packing creeps)
  /// Mass scaling during generation only (docs/model.md §4.8: allowed for static equilibration): the
  /// packing rearranges and the platen travels sqrt(f) times further per step. Masses are restored
  /// and velocities zeroed at the end. 1 = none.
  Real density_scaling = 1;
  std::uint64_t seed = 1;
  std::uint8_t group = 0;
  /// docs/model.md D15: the lattice is filled in complete layers (ceil(N / per-layer) of them) and the
  /// spheres beyond N are removed at random from the whole column (seeded), so no end of the sample
  /// is a partial layer; the top platen starts as far above the top layer as the bottom one is below
  /// the bottom layer (half a lattice spacing). false: the lattice filled from the bottom up until N
  /// (a partial top layer) and the top platen at the highest full-size sphere top (the old scheme).
  bool complete_layers = true;
  /// The spheres' size on the lattice as a fraction of their final size; radius growth takes them from
  /// it to 1 (docs/model.md §4.13). 0.7: the packing stays close to the lattice (a near-simple-cubic
  /// fabric, layered along z with the lattice spacing); smaller starts give room to jitter and rearrange.
  Real start_size = 0.7;
  /// false: each lattice point jittered by +-2.5 % of the spacing in x and y only (the original scheme);
  /// true: in x, y and z by up to +-(a - start_size d_max) / 2, the most that never makes two
  /// neighbours overlap, so no lattice plane survives as a plane of centres.
  bool jitter_xyz = false;
  /// Steps of free flight before the growth (0: none): every sphere gets a seeded random velocity
  /// (each component uniform in +-3 d_max / (mixing_steps dt), so it could cross ~3 d_max), the
  /// platens held still, then the velocities are zeroed. At the start size the pack is a dilute gas
  /// (mean free path ~ a spacing), so the flight mixes the lattice away; the growth and the affine
  /// compaction alone keep its planes (docs/model.md §4.13). The speed is capped at 2 % of the
  /// smallest start radius per step, so below ~300 steps (reference sizes) the flight is shorter.
  std::uint64_t mixing_steps = 0;
};
struct CylinderSample {
  std::size_t bottom = 0, top = 0, cylinder = 0;  ///< wall indices
  Real height = 0;                                ///< platen separation at the end [m]
  std::uint64_t steps = 0;                        ///< steps the preparation took
  /// Checkpoint fields (archive.hpp).
  template <class V> void fields(V& v) {
    v("bottom", bottom), v("top", top), v("cylinder", cylinder), v("height", height), v("steps", steps);
  }
};
/// The generation's starting lattice at s0 x the final radii (see CylinderSampleSpec::complete_layers)
/// and the top platen's starting height. spacing: the lattice pitch for the target porosity at full size.
struct CylinderLattice {
  std::vector<ParticleSpec> specs;
  Real z_top = 0;
};
CylinderLattice cylinder_lattice(const CylinderSampleSpec& spec, const ParticleSpec& material, Real spacing, Real s0);

/// Generates the sample by radius expansion from 70 % radii on a lattice, relaxes it, then moves the
/// top platen down until both platens carry `target_stress`, and finally sets mu to its value.
/// The simulation's parameters (dt, damping) are set by this function: 0.8 of the critical estimate.
/// Equivalent to begin_cylinder_sample followed by continue_cylinder_sample without a monitor.
CylinderSample prepare_cylinder_sample(Simulation& sim, const CylinderSampleSpec& spec);

/// Where prepare_cylinder_sample is between two of its steps: with the Simulation's own state, all it
/// needs to continue bit-identically (a checkpoint stores it by its fields()).
struct CylinderSampleState {
  enum Phase : std::int32_t { growth = 1, consolidation = 2, relaxation = 3, done = 4 };
  std::int32_t phase = growth;
  std::int32_t growth_done = 0;                       ///< radius-growth increments completed (of 50)
  std::int32_t growth_steps = 0;                      ///< servo steps of the current increment (of 400)
  std::int32_t settled = 0;                           ///< consecutive consolidation steps within 5 % of the target
  static constexpr std::int32_t kSettledSteps = 200;  ///< settled this long: consolidated
  /// The consolidation ended settled at the target, not at its step cap.
  bool consolidated() const { return settled >= kSettledSteps; }
  std::uint64_t consolidation_steps = 0;  ///< consolidation steps taken (<= max_consolidation_steps)
  std::uint64_t relaxation_steps = 0;     ///< steps of the final relaxation (of 200)
  std::uint64_t step0 = 0;                ///< the Simulation's step count when the preparation began
  std::uint64_t mixing_done = 0;          ///< free-flight steps taken (of spec.mixing_steps)
  Real v_prev[2] = {0, 0};                ///< the platens' servo velocities of the last step (top, bottom)
  Real sig_top = 0, sig_bot = 0;          ///< the platen stresses seen by the last servo update [Pa]
  CylinderSample out;                     ///< wall indices from the start; height and steps once done
  /// Checkpoint fields (archive.hpp).
  template <class V> void fields(V& v) {
    v("phase", phase), v("growth_done", growth_done), v("growth_steps", growth_steps), v("settled", settled);
    v("consolidation_steps", consolidation_steps), v("relaxation_steps", relaxation_steps), v("step0", step0);
    v("mixing_done", mixing_done);
    v("v_prev", v_prev), v("sig_top", sig_top), v("sig_bot", sig_bot), v("out", out);
  }
};
/// Called after every step of continue_cylinder_sample; returning false stops the preparation there.
using CylinderSampleMonitor = std::function<bool(const CylinderSampleState&)>;
/// prepare_cylinder_sample in two parts, so that a caller can show progress, checkpoint and stop it:
/// begin_ sets the scene up (lattice, platens, cylinder, parameters) and returns the state before the
/// first step; continue_ runs the preparation from `state` (from the start, or from where a monitor
/// stopped it, also after a save and load of the Simulation and the state). Returns true when the
/// sample is ready (state.out complete, state.phase == done), false when `monitor` returned false.
CylinderSampleState begin_cylinder_sample(Simulation& sim, const CylinderSampleSpec& spec);
bool continue_cylinder_sample(Simulation& sim, const CylinderSampleSpec& spec, CylinderSampleState& state,
                              const CylinderSampleMonitor& monitor = {});

/// Multiplies the radius of every free sample particle of sortable blocks by `factor` (radius
/// expansion), at constant density and momentum, and requests a neighbour rebuild.
void grow_radii(Simulation& sim, Real factor);

}  // namespace dem::core
