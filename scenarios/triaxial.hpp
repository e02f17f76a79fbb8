// The triaxial test, end to end (issue 5; docs/model.md §4.13): generate (or load) the sample, bond it,
// install the membrane, confine with the servo platen, shear under strain control, with measurement
// spheres, history, summary, snapshots, plots and checkpoints. Configuration and orchestration only:
// the physics lives in core/ and membrane/.
#pragma once
#include <string>
#include "config.hpp"

namespace dem::scenarios {

struct RunOptions {
  std::string out_dir;     ///< output folder (created)
  bool quiet = false;      ///< no progress output
  int threads = 0;         ///< worker threads actually used (reported in summary.json)
  bool plots = true;       ///< run the plot script at the end
  bool overwrite = false;  ///< a previous run in out_dir is moved aside (deleted at the first checkpoint)
};

/// Process exit codes of `triax run` (the CLI contract).
enum ExitCode : int { kExitOk = 0, kExitBadInput = 2, kExitNumerical = 3, kExitInterrupted = 130 };

/// Runs scenario `s` from the start into opt.out_dir. Returns an ExitCode. Everything that can be
/// checked first is (the saved sample, the output directory, its lock, the free space) before the
/// directory is touched: bad input gives kExitBadInput with a message on stderr and leaves it as it
/// was. A directory holding a previous run is refused unless opt.overwrite (run_dir.hpp); a failure
/// before the first checkpoint puts the directory back as it was.
int run_triaxial(const Scenario& s, const RunOptions& opt);

/// Continues the run in `dir` from its last checkpoint (DIR/config.toml is the scenario). A missing
/// checkpoint, a finished run, a directory locked by another process, and a truncated, corrupted,
/// foreign, incompatible or inconsistent checkpoint are refused with kExitBadInput, the directory
/// unchanged.
int resume_triaxial(const std::string& dir, RunOptions opt);

}  // namespace dem::scenarios
