// triax: the TriaxDEM command-line front end.
#include <CLI/CLI.hpp>
#include <cstdio>
#include <tbb/global_control.h>
#include <memory>
#include "dem/config.hpp"
#include "dem/kernels/simd.hpp"
#include "demo.hpp"

int main(int argc, char** argv) {
  CLI::App app{"TriaxDEM: DEM triaxial tests with a flexible bonded-particle membrane"};
  app.set_version_flag("--version", std::string("triax ") + DEM_VERSION + " (git " + DEM_GIT_HASH + ", " +
                                        DEM_COMPILER + ", SIMD " + xsimd::default_arch::name() + " x" +
                                        std::to_string(dem::kernels::kBatch) + ")");
  app.require_subcommand(1);
  int threads = 0;
  app.add_option("--threads", threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 1024));

  auto* demo = app.add_subcommand("demo", "engine demo: spheres settle in a rigid cylinder, then a platen compresses them");
  dem::scenarios::DemoOptions opt;
  demo->add_option("--n", opt.n_particles, "number of spheres")->check(CLI::Range(1, 10000000));
  demo->add_option("--seed", opt.seed, "random seed");
  demo->add_option("--strain", opt.compress_strain, "axial strain of the compression stage")->check(CLI::Range(0.0, 0.5));
  demo->add_flag("--quiet", opt.quiet, "print only the summary");
  demo->add_option("--threads", threads, "worker threads (0 = all cores)")->check(CLI::Range(0, 1024));

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  std::unique_ptr<tbb::global_control> gc;
  if (threads > 0)
    gc = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                               static_cast<std::size_t>(threads));
  try {
    if (*demo) return dem::scenarios::run_demo(opt);
  } catch (const std::invalid_argument& e) {
    std::fprintf(stderr, "triax: invalid input: %s\n", e.what());
    return 2;
  }
  return 0;
}
