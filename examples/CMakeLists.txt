# Example programs: thin command-line tools over the library, one folder per topic (examples/README.md). They read
# their flags with CLI11 (common/t2a_cli.hpp); the pipeline's flags are declared once (common/t2a_pipeline_flags.hpp).
find_package(CLI11 CONFIG REQUIRED)
set(t2a_examples_common "${CMAKE_CURRENT_SOURCE_DIR}/common")
function(t2a_add_example name)
  add_executable(${name} ${ARGN})
  target_include_directories(${name} PRIVATE "${t2a_examples_common}")
  target_link_libraries(${name} PRIVATE track2act::track2act CLI11::CLI11 track2act_dev_flags)
  # Every program in one folder of the build, build/examples/, where the scripts and docs run them from.
  set_target_properties(${name} PROPERTIES RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/examples")
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

add_subdirectory(predict)  # t2a-predict, t2a-eval-tracks, t2a-inspect: the library alone
if(TRACK2ACT_BUILD_SIM)    # the MuJoCo simulated robot: t2a-sim, t2a-run, t2a-eval, t2a-make-dataset
  add_subdirectory(sim)
endif()
add_subdirectory(spot)     # t2a-spot: only with -DTRACK2ACT_BUILD_SPOT=ON and the Spot C++ SDK
