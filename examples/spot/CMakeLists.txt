# t2a-spot: the Spot adapter (spot_robot.hpp) over the Boston Dynamics Spot C++ SDK, and the Spot emulator that
# tests it (emulator/: a gRPC server from the SDK's protos, backed by the simulated robot). OFF by default; when ON
# the SDK must be installed as the CMake package `bosdyn` (tools/build-spot-sdk.sh builds and installs it from a
# checkout with Debian's gRPC and Protobuf; the SDK's own install works too) with the targets bosdyn::bosdyn_client
# (or bosdyn::bosdyn_client_static) and, for the emulator, bosdyn::bosdyn_api.
option(TRACK2ACT_BUILD_SPOT "Build the Spot adapter example t2a-spot and the Spot emulator (needs the Spot C++ SDK)" OFF)
if(TRACK2ACT_BUILD_SPOT)
  find_package(bosdyn CONFIG QUIET)
  if(NOT bosdyn_FOUND OR NOT (TARGET bosdyn::bosdyn_client OR TARGET bosdyn::bosdyn_client_static))
    message(FATAL_ERROR
      "TRACK2ACT_BUILD_SPOT is ON but the Spot C++ SDK (CMake package 'bosdyn') was not found.\n"
      "Build and install it from a checkout of https://github.com/boston-dynamics/spot-cpp-sdk with\n"
      "  bash tools/build-spot-sdk.sh <checkout> <prefix>\n"
      "then point CMake at it with -DCMAKE_PREFIX_PATH=<prefix> (or -Dbosdyn_DIR=<prefix>/lib/cmake/bosdyn).\n"
      "Or configure with -DTRACK2ACT_BUILD_SPOT=OFF (the default). See examples/spot/README.md.")
  endif()
  if(TARGET bosdyn::bosdyn_client)
    set(t2a_bosdyn_client bosdyn::bosdyn_client)
  else()
    set(t2a_bosdyn_client bosdyn::bosdyn_client_static)
  endif()
  t2a_add_example(t2a-spot ${CMAKE_CURRENT_LIST_DIR}/t2a_spot_main.cpp)
  target_include_directories(t2a-spot PRIVATE "${CMAKE_CURRENT_LIST_DIR}")
  # openssl_at_exit.hpp calls OpenSSL itself (gRPC links it too, but not for us).
  find_package(OpenSSL REQUIRED COMPONENTS Crypto)
  target_link_libraries(t2a-spot PRIVATE ${t2a_bosdyn_client} OpenSSL::Crypto)
  message(STATUS "track2act: building t2a-spot against the Spot C++ SDK ${bosdyn_VERSION} (${bosdyn_DIR})")

  # The emulator needs the simulated robot (examples/sim) and the SDK's generated services (bosdyn_api).
  if(TARGET track2act_sim)
    find_package(gRPC CONFIG REQUIRED)
    add_library(t2a_spot_emulator STATIC ${CMAKE_CURRENT_LIST_DIR}/emulator/spot_emulator.cpp
                                         ${CMAKE_CURRENT_LIST_DIR}/emulator/emulated_episode.cpp
                                         ${CMAKE_CURRENT_LIST_DIR}/emulator/soak.cpp)
    target_include_directories(t2a_spot_emulator PUBLIC "${CMAKE_CURRENT_LIST_DIR}")
    target_link_libraries(t2a_spot_emulator PUBLIC track2act_sim ${t2a_bosdyn_client} gRPC::grpc++ OpenSSL::Crypto
                                            PRIVATE track2act_dev_flags)
    target_link_libraries(t2a-spot PRIVATE t2a_spot_emulator)
    target_compile_definitions(t2a-spot PRIVATE T2A_SPOT_EMULATOR=1)
    t2a_add_example(t2a-spot-emulator ${CMAKE_CURRENT_LIST_DIR}/emulator/t2a_spot_emulator_main.cpp)
    target_link_libraries(t2a-spot-emulator PRIVATE t2a_spot_emulator)
    t2a_add_example(t2a-spot-soak ${CMAKE_CURRENT_LIST_DIR}/emulator/t2a_spot_soak_main.cpp)
    target_link_libraries(t2a-spot-soak PRIVATE t2a_spot_emulator)
    # Every Spot program (and its tests, below) as one target: make builds several --target arguments one after
    # another, one target at a time, and this target's dependencies side by side (CI's Spot stage).
    add_custom_target(t2a_spot_all)
    add_dependencies(t2a_spot_all t2a-spot t2a-spot-emulator t2a-spot-soak)
    if(TRACK2ACT_BUILD_TESTS AND COMMAND t2a_add_test)
      find_package(GTest REQUIRED)  # imported targets are scoped to the folder that finds them
      include(GoogleTest)
      t2a_add_test(t2a_tests_spot ${PROJECT_SOURCE_DIR}/tests/spot/test_spot_emulator.cpp)
      target_link_libraries(t2a_tests_spot PRIVATE t2a_spot_emulator)
      add_dependencies(t2a_spot_all t2a_tests_spot)
      target_compile_definitions(t2a_tests_spot PRIVATE
                                 T2A_MODELS_DIR="${PROJECT_SOURCE_DIR}/models"
                                 T2A_TASKS_DIR="${PROJECT_SOURCE_DIR}/examples/sim/tasks")
      # Named like the gtests so that CI's `ctest -R '^SpotEmulator\.'` runs it.
      add_test(NAME SpotEmulator.CliPipelineFlags
               COMMAND /bin/sh ${PROJECT_SOURCE_DIR}/tests/spot/test_spot_cli.sh ${PROJECT_SOURCE_DIR}
                       $<TARGET_FILE:t2a-spot> ${CMAKE_CURRENT_BINARY_DIR}/spot_cli_work)
      set_tests_properties(SpotEmulator.CliPipelineFlags PROPERTIES TIMEOUT 300)
      add_test(NAME SpotEmulator.CliAgainstTheServerProcess
               COMMAND /bin/sh ${PROJECT_SOURCE_DIR}/tests/spot/test_spot_server.sh ${PROJECT_SOURCE_DIR}
                       $<TARGET_FILE:t2a-spot> $<TARGET_FILE:t2a-spot-emulator> ${CMAKE_CURRENT_BINARY_DIR}/spot_server_work)
      set_tests_properties(SpotEmulator.CliAgainstTheServerProcess PROPERTIES TIMEOUT 300)
      # The soak itself runs outside CI (docs/results.md); three of its episodes keep the program working.
      add_test(NAME SpotEmulator.SoakProgram
               COMMAND t2a-spot-soak --task ${PROJECT_SOURCE_DIR}/examples/sim/tasks/drawer_open.json
                       --episodes 3 --seed 7 --fault none --fault hung_images --fault lease_taken)
      set_tests_properties(SpotEmulator.SoakProgram PROPERTIES TIMEOUT 300)
    endif()
  else()
    message(STATUS "track2act: the Spot emulator needs TRACK2ACT_BUILD_SIM=ON; building t2a-spot without it")
  endif()
endif()
