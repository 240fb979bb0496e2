# Example programs: thin command-line tools over the library.
function(t2a_add_example name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE track2act::track2act track2act_dev_flags)
  install(TARGETS ${name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

file(GLOB t2a_example_topics CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/*.cmake")
list(FILTER t2a_example_topics EXCLUDE REGEX "/spot\\.cmake$")  # after the simulated robot, which its emulator needs
t2a_add_example(t2a-inspect t2a_inspect.cpp)
foreach(topic ${t2a_example_topics})
  include(${topic})
endforeach()

# The simulated robot (MuJoCo, headless EGL rendering). Without TRACK2ACT_BUILD_SIM the other programs build without MuJoCo.
if(TRACK2ACT_BUILD_SIM)
  include(${CMAKE_CURRENT_SOURCE_DIR}/sim/sim.cmake)
  t2a_add_example(t2a-sim sim/t2a_sim_main.cpp)
  target_link_libraries(t2a-sim PRIVATE track2act_sim)
  target_compile_definitions(t2a-sim PRIVATE T2A_DEFAULT_TASK_DIR="${CMAKE_CURRENT_SOURCE_DIR}/sim/tasks")
  # The full pipeline on the simulated robot: one episode (t2a-run) and the success table over tasks (t2a-eval).
  t2a_add_example(t2a-run sim/t2a_run_main.cpp)
  target_link_libraries(t2a-run PRIVATE track2act_sim)
  t2a_add_example(t2a-eval sim/t2a_eval_main.cpp)
  target_link_libraries(t2a-eval PRIVATE track2act_sim)
  target_compile_definitions(t2a-eval PRIVATE T2A_DEFAULT_TASK_DIR="${CMAKE_CURRENT_SOURCE_DIR}/sim/tasks")
endif()

include(${CMAKE_CURRENT_SOURCE_DIR}/spot.cmake)
