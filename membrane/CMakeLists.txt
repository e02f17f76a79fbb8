# dem_membrane_params: the membrane's parameters alone (params.hpp, header-only), for the scenario files.
add_library(dem_membrane_params INTERFACE)
add_library(dem::membrane_params ALIAS dem_membrane_params)
target_include_directories(dem_membrane_params INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dem_membrane_params INTERFACE dem::kernels)

# dem_membrane: the rows x cols ring array of the bonded-particle membrane and everything reading it.
add_library(dem_membrane src/membrane.cpp src/membrane_state.cpp src/ring_bonds.cpp)
add_library(dem::membrane ALIAS dem_membrane)
target_include_directories(dem_membrane PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dem_membrane PUBLIC dem::core dem::membrane_params PRIVATE dem_warnings)
