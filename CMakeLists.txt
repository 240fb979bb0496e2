# track2act: a header-only C++17 library of the Track2Act manipulation pipeline.
cmake_minimum_required(VERSION 3.25)
project(track2act VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Track2Act: point-track prediction, robust PnP and residual policies as C++17 headers")

option(TRACK2ACT_BUILD_TESTS "Build the unit tests" ${PROJECT_IS_TOP_LEVEL})
option(TRACK2ACT_BUILD_EXAMPLES "Build the example programs" ${PROJECT_IS_TOP_LEVEL})
option(TRACK2ACT_BUILD_SIM "Build the MuJoCo simulated robot and what uses it (t2a-sim, t2a-run, t2a-eval, t2a-make-dataset, their tests)" ON)
option(TRACK2ACT_BUILD_BENCHMARKS "Build the Google Benchmark microbenchmarks" ${PROJECT_IS_TOP_LEVEL})
option(TRACK2ACT_BUILD_FUZZERS "Build libFuzzer targets (needs clang)" OFF)
option(TRACK2ACT_BUILD_HEADER_CHECKS "Compile every public header alone as C++17 and C++20" OFF)
option(TRACK2ACT_WERROR "Treat warnings as errors in the project's own targets" OFF)
option(TRACK2ACT_NATIVE "Build the project's own targets with -march=native" ON)
set(TRACK2ACT_SANITIZE "" CACHE STRING "Sanitizers for the project's own targets, e.g. address,undefined")

if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")

# Dependencies: all from Debian 12 packages (see tools/setup-debian.sh).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(CGAL 5.5 REQUIRED)
find_package(Threads REQUIRED)
find_package(JPEG REQUIRED)   # libjpeg-turbo: the JPEG decoder of io/image.hpp
include(track2act_stb)   # defines track2act::stb (Debian's libstb has no CMake config)

# Components: INTERFACE targets that each carry only their own dependencies, so that a consumer who wants PnP needs
# Eigen alone (find_package(track2act CONFIG COMPONENTS geometry)). track2act::track2act is all of them.
#   core      Tracks, images as pixel buffers, errors, the thread pool       Eigen, Threads
#   geometry  camera, SE(3), P3P, RANSAC, PnP, Algorithm 1, trajectories      core
#   io        safetensors, PNG / JPEG, tracks / points files, typed JSON       core, nlohmann_json, stb, libjpeg
#   motion    SE(3) smoothing (Ceres), point clouds (CGAL)                     geometry, Ceres, CGAL
#   nn        layers, ResNet18-GN, DiT, samplers                               io
#   predict   TrackPredictor, query points, the track metric, goal alignment   nn, geometry
#   policy    open-loop plan, plan_from_tracks, residual policy                motion, nn
#   robot     robot interface, safety, executor                                policy
#   pipeline  run_pipeline (the whole episode in one call), policy corrector     robot, predict
set(TRACK2ACT_COMPONENTS core geometry io motion nn predict policy robot pipeline)
function(t2a_component name)
  add_library(track2act_${name} INTERFACE)
  add_library(track2act::${name} ALIAS track2act_${name})
  set_target_properties(track2act_${name} PROPERTIES EXPORT_NAME ${name})
  target_link_libraries(track2act_${name} INTERFACE ${ARGN})
endfunction()
t2a_component(core Eigen3::Eigen Threads::Threads)
target_compile_features(track2act_core INTERFACE cxx_std_17)
target_include_directories(track2act_core INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
t2a_component(geometry track2act::core)
t2a_component(io track2act::core nlohmann_json::nlohmann_json track2act::stb JPEG::JPEG)
t2a_component(motion track2act::geometry Ceres::ceres CGAL::CGAL)
t2a_component(nn track2act::io)
t2a_component(predict track2act::nn track2act::geometry)
t2a_component(policy track2act::motion track2act::nn)
t2a_component(robot track2act::policy)
t2a_component(pipeline track2act::robot track2act::predict)

add_library(track2act INTERFACE)
add_library(track2act::track2act ALIAS track2act)
target_link_libraries(track2act INTERFACE track2act::pipeline)

# Flags for the project's own programs (tests, examples, benchmarks); never forced on consumers.
add_library(track2act_dev_flags INTERFACE)
target_compile_options(track2act_dev_flags INTERFACE -Wall -Wextra -Wpedantic)
if(TRACK2ACT_WERROR)
  target_compile_options(track2act_dev_flags INTERFACE -Werror)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports false -Wmaybe-uninitialized and -Wuninitialized inside its own avx512fintrin.h
  # (docs/design.md §8; the second shows with sanitizers and with ceres::Jet code). clang 14 checks both.
  target_compile_options(track2act_dev_flags INTERFACE -Wno-maybe-uninitialized -Wno-uninitialized)
endif()
if(TRACK2ACT_NATIVE)
  target_compile_options(track2act_dev_flags INTERFACE -march=native)
endif()
if(TRACK2ACT_SANITIZE)
  target_compile_options(track2act_dev_flags INTERFACE -fsanitize=${TRACK2ACT_SANITIZE} -fno-omit-frame-pointer
                                                       -fno-sanitize-recover=all)
  target_link_options(track2act_dev_flags INTERFACE -fsanitize=${TRACK2ACT_SANITIZE})
endif()

if(TRACK2ACT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(TRACK2ACT_BUILD_HEADER_CHECKS)
  add_subdirectory(tests/headers)
endif()
if(TRACK2ACT_BUILD_EXAMPLES AND EXISTS "${PROJECT_SOURCE_DIR}/examples/CMakeLists.txt")
  add_subdirectory(examples)
endif()
if(TRACK2ACT_BUILD_BENCHMARKS AND EXISTS "${PROJECT_SOURCE_DIR}/benchmarks/CMakeLists.txt")
  add_subdirectory(benchmarks)
endif()
if(TRACK2ACT_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()

# Installation: headers, the INTERFACE targets and a package config for find_package(track2act CONFIG
# [COMPONENTS ...]), which looks only for the dependencies of the components asked for.
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
list(TRANSFORM TRACK2ACT_COMPONENTS PREPEND track2act_ OUTPUT_VARIABLE t2a_component_targets)
install(TARGETS track2act ${t2a_component_targets} EXPORT track2actTargets)
install(EXPORT track2actTargets NAMESPACE track2act:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/track2act)
install(FILES cmake/track2act_stb.cmake DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/track2act)
configure_package_config_file(cmake/track2actConfig.cmake.in
  ${PROJECT_BINARY_DIR}/track2actConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/track2act)
# Header-only: any architecture may consume the package.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/track2actConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/track2actConfig.cmake ${PROJECT_BINARY_DIR}/track2actConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/track2act)
