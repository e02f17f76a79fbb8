// Catch2 main: applies DEM_THREADS (if set) through tbb::global_control for the whole test run.
#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>
#include <cstdlib>
#include <memory>
#include <tbb/global_control.h>

int main(int argc, char* argv[]) {
  std::unique_ptr<tbb::global_control> gc;
  if (const char* t = std::getenv("DEM_THREADS")) {
    const long n = std::strtol(t, nullptr, 10);
    if (n > 0)
      gc = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                 static_cast<std::size_t>(n));
  }
  return Catch::Session().run(argc, argv);
}
