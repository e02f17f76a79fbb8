# SPDX-License-Identifier: MIT
cmake_minimum_required(VERSION 3.25)
project(TriaxDEM VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(DEM_BUILD_TESTS "Build the Catch2 test suite" ON)
option(DEM_BUILD_BENCH "Build the Google Benchmark programs" OFF)
option(DEM_BUILD_SCENARIOS "Build the triax CLI and scenario executables" ON)
# The SIMD instruction set, chosen at build time. Results do not depend on it (bitwise identical
# trajectories for every choice: fixed 8 virtual lanes, no FP contraction, no libm in the
# trajectory; docs/determinism.md), only speed does. native = the build machine's widest ISA.
set(DEM_SIMD "native" CACHE STRING "native|avx512|avx2|sse4|neon|scalar")
set_property(CACHE DEM_SIMD PROPERTY STRINGS native avx512 avx2 sse4 neon scalar)
if(NOT DEM_SIMD MATCHES "^(native|avx512|avx2|sse4|neon|scalar)$")
  message(FATAL_ERROR "DEM_SIMD='${DEM_SIMD}' is not one of native|avx512|avx2|sse4|neon|scalar")
endif()
set(DEM_SANITIZER "none" CACHE STRING "none|asan_ubsan|tsan")
set_property(CACHE DEM_SANITIZER PROPERTY STRINGS none asan_ubsan tsan)
if(NOT DEM_SANITIZER MATCHES "^(none|asan_ubsan|tsan)$")
  message(FATAL_ERROR "DEM_SANITIZER='${DEM_SANITIZER}' is not one of none|asan_ubsan|tsan")
endif()

find_package(TBB CONFIG REQUIRED)
find_package(xsimd REQUIRED)
find_package(Eigen3 REQUIRED NO_MODULE)

# Warnings: linked PRIVATE everywhere; -Werror comes from CMAKE_COMPILE_WARNING_AS_ERROR in presets.
add_library(dem_warnings INTERFACE)
target_compile_options(dem_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wdouble-promotion
                                              -Wconversion -Wno-sign-conversion)
# GCC 12's AVX-512 intrinsic headers trip -W(maybe-)uninitialized on _mm512_undefined_* (GCC bug
# 105593, fixed in GCC 13); silence only those two, only for GCC < 13.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(dem_warnings INTERFACE -Wno-uninitialized -Wno-maybe-uninitialized)
endif()

# Build-wide code-generation flags (never via CMAKE_CXX_FLAGS).
add_library(dem_arch INTERFACE)
# No contraction of a*b + c into an FMA: whether the compiler fuses depends on the ISA (and on the
# scalar vs vector path), which would make results depend on the machine. Never -ffast-math.
target_compile_options(dem_arch INTERFACE -ffp-contract=off)
# GCC 12's SLP vectoriser miscompiles an aggregate store under -march=native on Skylake-AVX512
# tuning (measured on an Intel Xeon VM: `SimParams p = exact_params(dt); p.gravity = {0, 0, g};`
# left gravity = {dt, skin, g}, and test_contact_validation case 4 failed; x86-64-v4, -mtune=generic
# or -fno-tree-slp-vectorize each give the right values). The kernels are explicit xsimd batches,
# so SLP only touched scalar glue: it is switched off for GCC < 13.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  target_compile_options(dem_arch INTERFACE -fno-tree-slp-vectorize)
endif()
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  set(DEM_IS_X86 ON)
else()
  set(DEM_IS_X86 OFF)
endif()
if(DEM_SIMD STREQUAL "native")
  target_compile_options(dem_arch INTERFACE -march=native)
elseif(DEM_SIMD MATCHES "^(avx512|avx2|sse4)$")
  if(NOT DEM_IS_X86)
    message(FATAL_ERROR "DEM_SIMD=${DEM_SIMD} needs an x86-64 target (this is ${CMAKE_SYSTEM_PROCESSOR})")
  endif()
  set(_dem_march_avx512 x86-64-v4)
  set(_dem_march_avx2 x86-64-v3)
  set(_dem_march_sse4 x86-64-v2)
  target_compile_options(dem_arch INTERFACE -march=${_dem_march_${DEM_SIMD}})
elseif(DEM_SIMD STREQUAL "neon")
  if(DEM_IS_X86)
    message(FATAL_ERROR "DEM_SIMD=neon needs an aarch64 target (this is ${CMAKE_SYSTEM_PROCESSOR})")
  endif()
  target_compile_options(dem_arch INTERFACE -march=armv8-a)
else()  # scalar: no SIMD batches at all (every kernel runs its T = Real path), baseline ISA
  if(DEM_IS_X86)
    target_compile_options(dem_arch INTERFACE -march=x86-64)
  endif()
  target_compile_definitions(dem_arch INTERFACE DEM_SIMD_SCALAR)
endif()
if(DEM_SANITIZER STREQUAL "asan_ubsan")
  target_compile_options(dem_arch INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                                            -fno-sanitize-recover=undefined)
  target_link_options(dem_arch INTERFACE -fsanitize=address,undefined)
elseif(DEM_SANITIZER STREQUAL "tsan")
  target_compile_options(dem_arch INTERFACE -fsanitize=thread -fno-omit-frame-pointer)
  # See kernels/exec.hpp: fixed blocks on std::threads, which TSan can see (libtbb is uninstrumented).
  target_compile_definitions(dem_arch INTERFACE DEM_EXEC_STD_THREADS)
  target_link_options(dem_arch INTERFACE -fsanitize=thread)
endif()

# Git hash for `triax --version`.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE DEM_GIT_HASH OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT DEM_GIT_HASH)
  set(DEM_GIT_HASH "unknown")
endif()
# Re-run this configure step when HEAD moves (a commit, a checkout), so that the hash is never stale.
execute_process(COMMAND git rev-parse --absolute-git-dir WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE DEM_GIT_DIR OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(DEM_GIT_DIR AND EXISTS "${DEM_GIT_DIR}/HEAD")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${DEM_GIT_DIR}/HEAD")
  execute_process(COMMAND git symbolic-ref -q HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                  OUTPUT_VARIABLE DEM_GIT_REF OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  foreach(f "${DEM_GIT_DIR}/${DEM_GIT_REF}" "${DEM_GIT_DIR}/packed-refs")
    if(DEM_GIT_REF AND EXISTS "${f}" AND NOT IS_DIRECTORY "${f}")
      set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${f}")
    endif()
  endforeach()
endif()
configure_file(cmake/config.hpp.in ${CMAKE_BINARY_DIR}/generated/dem/config.hpp @ONLY)

add_subdirectory(kernels)
add_subdirectory(core)
add_subdirectory(membrane)
if(DEM_BUILD_SCENARIOS)
  add_subdirectory(scenarios)
endif()
if(DEM_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(DEM_BUILD_BENCH)
  add_subdirectory(bench)
endif()
# The performance regression check of .ci/run (issue 18): no Google Benchmark needed.
if(DEM_BUILD_TESTS OR DEM_BUILD_BENCH)
  add_executable(perf_check bench/perf_check.cpp)
  target_link_libraries(perf_check PRIVATE dem::core dem_warnings)
  set_target_properties(perf_check PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
endif()
