# t2a-spot: the Spot adapter (spot_robot.hpp) over the Boston Dynamics Spot C++ SDK. OFF by default; when ON the SDK
# must be installed: its CMake package is `bosdyn` (lib/cmake/bosdyn/bosdynConfig.cmake, targets
# bosdyn::bosdyn_client or bosdyn::bosdyn_client_static), which itself needs Protobuf, gRPC, Eigen3 and CLI11 configs.
include_guard(GLOBAL)
option(TRACK2ACT_BUILD_SPOT "Build the Spot adapter example t2a-spot (needs the Spot C++ SDK)" OFF)
if(TRACK2ACT_BUILD_SPOT)
  find_package(bosdyn CONFIG QUIET)
  if(NOT bosdyn_FOUND OR NOT (TARGET bosdyn::bosdyn_client OR TARGET bosdyn::bosdyn_client_static))
    message(FATAL_ERROR
      "TRACK2ACT_BUILD_SPOT is ON but the Spot C++ SDK (CMake package 'bosdyn') was not found.\n"
      "Build and install https://github.com/boston-dynamics/spot-cpp-sdk (cpp/), then point CMake at it with\n"
      "  -DCMAKE_PREFIX_PATH=<sdk install prefix>      (the SDK's Debian package installs to /opt/spot-cpp-sdk)\n"
      "or\n"
      "  -Dbosdyn_DIR=<sdk install prefix>/lib/cmake/bosdyn\n"
      "The SDK's config also needs Protobuf, gRPC, Eigen3 and CLI11 CMake configs on CMAKE_PREFIX_PATH.\n"
      "Or configure with -DTRACK2ACT_BUILD_SPOT=OFF (the default). See examples/spot/README.md.")
  endif()
  t2a_add_example(t2a-spot ${CMAKE_CURRENT_LIST_DIR}/t2a_spot_main.cpp)
  target_include_directories(t2a-spot PRIVATE "${CMAKE_CURRENT_LIST_DIR}")
  if(TARGET bosdyn::bosdyn_client)
    target_link_libraries(t2a-spot PRIVATE bosdyn::bosdyn_client)
  else()
    target_link_libraries(t2a-spot PRIVATE bosdyn::bosdyn_client_static)
  endif()
  message(STATUS "track2act: building t2a-spot against the Spot C++ SDK ${bosdyn_VERSION} (${bosdyn_DIR})")
endif()
