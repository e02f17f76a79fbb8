# dem_core: owns memory (SoA particles, contacts, walls) and the time loop.
add_library(dem_core src/particle_store.cpp src/contact_store.cpp src/simulation.cpp src/scenes.cpp
                     src/bond_store.cpp src/state.cpp src/archive.cpp src/measure.cpp)
add_library(dem::core ALIAS dem_core)
target_include_directories(dem_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dem_core PUBLIC dem::kernels PRIVATE dem_warnings)
