# dem_membrane: the rows x cols ring array of the bonded-particle membrane (index arithmetic so far).
add_library(dem_membrane INTERFACE)
add_library(dem::membrane ALIAS dem_membrane)
target_include_directories(dem_membrane INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(dem_membrane INTERFACE dem::core)
