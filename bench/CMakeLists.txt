# Google Benchmark programs (DEM_BUILD_BENCH=ON, preset `bench`).
#   bm_contacts: micro benchmarks (neighbour rebuild, contact kernel scalar/SIMD, integrator)
#   bm_step:     macro benchmarks (full Simulation::step on the peer scene and a bidisperse scene)
#   peer_run:    the peer scene on a LAMMPS data file, one JSON line (bench/peers/run.sh)
#   roofline:    ceilings (add/mul peak, triad bandwidth) and per-phase time against the floor
#   scaling:     dense packing at 1e4, 1e5, 1e6 spheres: time per particle-step, memory per particle
# Settled packings are cached in the build tree (DEM_BENCH_CACHE_DIR) so repeated runs skip settling.
find_package(benchmark REQUIRED)

# Scene builders shared by both programs (compiled once).
add_library(dem_bench_scenes STATIC bench_scenes.cpp)
target_include_directories(dem_bench_scenes PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dem_bench_scenes PUBLIC dem::core PRIVATE dem_warnings)
target_compile_definitions(dem_bench_scenes PRIVATE DEM_BENCH_CACHE_DIR="${CMAKE_BINARY_DIR}")

add_executable(bm_contacts bm_contacts.cpp)
target_link_libraries(bm_contacts PRIVATE dem_bench_scenes dem::core benchmark::benchmark dem_warnings)

add_executable(bm_step bm_step.cpp)
target_link_libraries(bm_step PRIVATE dem_bench_scenes dem::core benchmark::benchmark dem_warnings)

add_executable(bm_bonds bm_bonds.cpp)
target_link_libraries(bm_bonds PRIVATE dem::core benchmark::benchmark dem_warnings)

add_executable(bm_membrane bm_membrane.cpp)
target_link_libraries(bm_membrane PRIVATE dem::membrane dem::core benchmark::benchmark dem_warnings)

# bench/peers: TriaxDEM on the peers' LAMMPS packing, timed the way bench/peers/run.sh times LAMMPS.
add_executable(peer_run peers/peer_run.cpp)
target_link_libraries(peer_run PRIVATE dem_bench_scenes dem::core TBB::tbb dem_warnings)

# bench/roofline: the machine's ceilings and each step phase against them (docs/performance.md "Roofline").
add_executable(roofline roofline.cpp)
target_link_libraries(roofline PRIVATE dem_bench_scenes dem::membrane dem::core TBB::tbb dem_warnings)

# bench/scaling: the dense packing at 1e4-1e6 spheres, time per particle-step and memory per particle.
add_executable(scaling scaling.cpp)
target_link_libraries(scaling PRIVATE dem::core TBB::tbb dem_warnings)
