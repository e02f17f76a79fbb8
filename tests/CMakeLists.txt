# Catch2 2.13 test suite, registered with ctest (labels: unit, validation, regression).
find_package(Catch2 2 REQUIRED)
add_library(dem_test_main OBJECT test_main.cpp)
target_link_libraries(dem_test_main PUBLIC Catch2::Catch2 dem::core)
# Catch's runner (its whole implementation, ~35 s at -O2 on a 2 GHz core) needs no optimisation.
set_source_files_properties(test_main.cpp PROPERTIES COMPILE_OPTIONS "-O0")

# catch.hpp precompiled once (~3 s of every test file's compile otherwise) and reused by every test:
# dem_test_pch has the tests' compile options exactly (GCC ignores a header whose options differ).
add_library(dem_test_pch OBJECT support/pch.cpp)
target_link_libraries(dem_test_pch PRIVATE dem::core dem::membrane Catch2::Catch2 dem_warnings Eigen3::Eigen)
target_include_directories(dem_test_pch PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_precompile_headers(dem_test_pch PRIVATE <catch2/catch.hpp>)

function(dem_add_test_executable name)
  add_executable(${name} ${ARGN} $<TARGET_OBJECTS:dem_test_main>)
  target_link_libraries(${name} PRIVATE dem::core dem::membrane Catch2::Catch2 dem_warnings Eigen3::Eigen)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_precompile_headers(${name} REUSE_FROM dem_test_pch)
endfunction()
function(dem_add_test name label)
  dem_add_test_executable(${name} ${ARGN})
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES LABELS ${label})
endfunction()

dem_add_test(test_contact_models unit unit/kernels/test_contact_models.cpp)
dem_add_test(test_simd_scalar unit unit/kernels/test_simd_scalar.cpp)
dem_add_test(test_lane_width unit unit/kernels/test_lane_width.cpp)
dem_add_test(test_detmath unit unit/kernels/test_detmath.cpp)
dem_add_test(test_particle_store unit unit/core/test_particle_store.cpp)
dem_add_test(test_neighbor_list unit unit/core/test_neighbor_list.cpp)
dem_add_test(test_api_misuse unit unit/core/test_api_misuse.cpp)
dem_add_test(test_scenes unit unit/core/test_scenes.cpp)
dem_add_test(test_archive unit unit/core/test_archive.cpp)
target_include_directories(test_archive PRIVATE ${PROJECT_SOURCE_DIR}/scenarios)
dem_add_test(test_membrane_geometry unit unit/membrane/test_membrane_geometry.cpp)
dem_add_test(test_ring_bonds unit unit/membrane/test_ring_bonds.cpp)
dem_add_test(test_contact_validation validation validation/test_contact_validation.cpp)
dem_add_test(test_stability validation validation/test_stability.cpp)
dem_add_test(test_energy validation validation/test_energy.cpp)
dem_add_test(test_membrane validation validation/test_membrane.cpp)
dem_add_test(test_membrane_fidelity validation validation/test_membrane_fidelity.cpp)
dem_add_test(test_membrane_monitors validation validation/test_membrane_monitors.cpp)
dem_add_test(test_thread_invariance regression regression/test_thread_invariance.cpp)
dem_add_test(test_bond_store unit unit/core/test_bond_store.cpp)
dem_add_test(test_bond_forces unit unit/kernels/test_bond_forces.cpp)
dem_add_test(test_bonds validation validation/test_bonds.cpp)
dem_add_test(test_bond_thread_invariance regression regression/test_bond_thread_invariance.cpp)
dem_add_test(test_measure validation validation/test_measure.cpp)
dem_add_test(test_servo validation validation/test_servo.cpp)
if(TARGET triax_config)
  dem_add_test(test_config unit unit/scenarios/test_config.cpp)
  target_link_libraries(test_config PRIVATE triax_config)
  target_compile_definitions(test_config PRIVATE TRIAX_REFERENCE_TOML="${PROJECT_SOURCE_DIR}/scenarios/reference.toml")
  # A test-only LD_PRELOAD library that fails writes to chosen files like a full disk (issue 16).
  add_library(triax_faultfs MODULE support/faultfs.cpp)
  target_link_libraries(triax_faultfs PRIVATE dem_warnings ${CMAKE_DL_LIBS})
  dem_add_test_executable(test_triax_e2e regression/test_triax_e2e.cpp)
  target_compile_definitions(test_triax_e2e PRIVATE TRIAX_EXE="$<TARGET_FILE:triax>"
                                                    TRIAX_FAULTFS="$<TARGET_FILE:triax_faultfs>")
  add_dependencies(test_triax_e2e triax triax_faultfs)
  # two ctest entries, the kill-and-resume cases (~240 s on the 2-core VM, their own reference run
  # included) and the rest (~190 s), so that ctest -j 2 can balance them against test_cross_isa and
  # test_paper_ci (one entry of ~360 s after test_paper_ci set CI's ctest time)
  add_test(NAME test_triax_e2e COMMAND test_triax_e2e "~[resume]")
  add_test(NAME test_triax_e2e_resume COMMAND test_triax_e2e "[resume]")
  set_tests_properties(test_triax_e2e PROPERTIES LABELS regression TIMEOUT 900 COST 190)
  set_tests_properties(test_triax_e2e_resume PROPERTIES LABELS regression TIMEOUT 900 COST 240)
  # Issue 16: a finished run is never touched, the lock, forged checkpoints, failed writes (smallest scene).
  dem_add_test(test_triax_safety regression regression/test_triax_safety.cpp)
  target_compile_definitions(test_triax_safety PRIVATE TRIAX_EXE="$<TARGET_FILE:triax>"
                                                       TRIAX_FAULTFS="$<TARGET_FILE:triax_faultfs>"
                                                       TRIAX_SANITIZER="${DEM_SANITIZER}")
  add_dependencies(test_triax_safety triax triax_faultfs)
  # (a sanitizer build runs 50-300x slower: measured 2026-12-17, ASan, the reference run past 120 s)
  if(DEM_SANITIZER STREQUAL "none")
    set_tests_properties(test_triax_safety PROPERTIES TIMEOUT 600)
  else()
    set_tests_properties(test_triax_safety PROPERTIES TIMEOUT 12000)
  endif()
  dem_add_test(test_cli unit unit/scenarios/test_cli.cpp)
  target_compile_definitions(test_cli PRIVATE TRIAX_EXE="$<TARGET_FILE:triax>" TRIAX_SANITIZER="${DEM_SANITIZER}"
                                              TRIAX_REFERENCE_TOML="${PROJECT_SOURCE_DIR}/scenarios/reference.toml")
  add_dependencies(test_cli triax)
  dem_add_test(test_analysis unit unit/scenarios/test_analysis.cpp)
  target_link_libraries(test_analysis PRIVATE triax_analysis)
  dem_add_test(test_output unit unit/scenarios/test_output.cpp)
  target_link_libraries(test_output PRIVATE triax_output)
  target_compile_definitions(test_output PRIVATE TRIAX_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/scenarios/plot_history.py")
endif()

# COST (seconds, measured on a 2-core 2 GHz Intel VM): a fresh clone has no ctest timing data, so
# without it ctest -j would start the three long tests last, in declaration order, and test_paper_ci
# (one thread) would run alone at the end (17 of CI's 26 minutes were ctest's).
set_tests_properties(test_membrane test_membrane_fidelity test_membrane_monitors PROPERTIES COST 30)

# Issue 14: the e2e scene's history.csv and summary.json are byte-identical for triax built for native,
# scalar and (where the CPU runs it) AVX2 (test_cross_isa.sh builds the other two with the test-scalar /
# test-avx2 presets if `make build-test` has not).
if(TARGET triax)
  add_test(NAME test_cross_isa COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/test_cross_isa.sh
                                       $<TARGET_FILE:triax> ${PROJECT_SOURCE_DIR})
  set_tests_properties(test_cross_isa PROPERTIES LABELS regression TIMEOUT 1500 COST 370)
endif()

# Issue 6: the CI-sized paper reproduction (scenarios/paper/paper.py --ci, ~1.5 min on 2 idle cores):
# a shell script with python asserts on results.json; exit 77 = skipped (no /usr/bin/python3 + matplotlib).
if(TARGET triax)
  add_test(NAME test_paper_ci COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/regression/test_paper_ci.sh
                                      $<TARGET_FILE:triax> ${PROJECT_SOURCE_DIR})
  set_tests_properties(test_paper_ci PROPERTIES LABELS regression TIMEOUT 900 SKIP_RETURN_CODE 77 COST 490)
endif()
