# dem_kernels: header-only pure math (contact laws, integration, reductions); TBB only in exec.hpp.
add_library(dem_kernels INTERFACE)
add_library(dem::kernels ALIAS dem_kernels)
target_include_directories(dem_kernels INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include
                                                 ${CMAKE_BINARY_DIR}/generated)
# Debian 12's xsimd target names an absent xtl library; xsimd is header-only, so take its include dir.
get_target_property(DEM_XSIMD_INCLUDE xsimd INTERFACE_INCLUDE_DIRECTORIES)
target_include_directories(dem_kernels SYSTEM INTERFACE ${DEM_XSIMD_INCLUDE})
target_link_libraries(dem_kernels INTERFACE TBB::tbb dem_arch)
target_compile_features(dem_kernels INTERFACE cxx_std_20)
