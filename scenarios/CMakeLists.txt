# The triax CLI (lands at build/<preset>/triax) and scenario executables: configuration only.
find_package(CLI11 CONFIG REQUIRED)
add_executable(triax triax.cpp demo.cpp)
target_link_libraries(triax PRIVATE dem::core dem::membrane CLI11::CLI11 dem_warnings)
set_target_properties(triax PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
