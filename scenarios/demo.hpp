// The engine demo scene: spheres settling in a rigid cylinder, then compressed between platens.
#pragma once
#include <cstddef>
#include <cstdint>

namespace dem::scenarios {

struct DemoOptions {
  std::size_t n_particles = 3000;
  std::uint64_t seed = 42;
  double compress_strain = 0.02;  ///< axial strain applied by the top platen after settling
  bool quiet = false;
};

/// Runs the demo; returns a process exit code (0 ok, 3 numerical failure).
int run_demo(const DemoOptions& opt);

}  // namespace dem::scenarios
