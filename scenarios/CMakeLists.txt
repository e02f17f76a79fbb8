# The triax CLI (lands at build/<preset>/triax) and scenario executables: configuration only.
find_package(CLI11 CONFIG REQUIRED)
find_package(tomlplusplus REQUIRED)

# Scenario files: parsing, --set overrides, validation, resolved TOML output, the reference file (no
# engine dependency but the membrane's parameter struct, whose members the [membrane] keys are).
add_library(triax_config STATIC config.cpp)
target_include_directories(triax_config PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(triax_config PUBLIC dem::membrane_params PRIVATE tomlplusplus::tomlplusplus dem::kernels dem_warnings
                                                                      dem_arch)

# Output writers of `triax run`: VTK snapshots (.vtp/.pvd), summary JSON, atomic writes, plot launcher,
# and the output directory as a unit (run_dir: previous run, --overwrite, lock, free space).
add_library(triax_output STATIC output.cpp run_dir.cpp)
target_include_directories(triax_output PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(triax_output PUBLIC dem::core dem::membrane_params PRIVATE dem_warnings)
target_compile_definitions(triax_output PRIVATE TRIAX_SCRIPTS_DIR="${PROJECT_SOURCE_DIR}/scenarios")

add_library(triax_analysis STATIC analysis.cpp)
target_include_directories(triax_analysis PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(triax_analysis PUBLIC dem::membrane PRIVATE dem_warnings)

add_executable(triax triax.cpp demo.cpp triaxial.cpp stages.cpp observers.cpp)
target_link_libraries(triax PRIVATE dem::core dem::membrane triax_config triax_output triax_analysis CLI11::CLI11 dem_warnings)
set_target_properties(triax PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
