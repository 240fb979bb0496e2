# t2a-make-dataset: training data (track samples, expert demonstrations) from the simulated robot.
# This file is globbed before examples/CMakeLists.txt includes sim/sim.cmake, so it includes it itself (guarded).
if(TRACK2ACT_BUILD_SIM)
  include(${CMAKE_CURRENT_LIST_DIR}/sim/sim.cmake)
  t2a_add_example(t2a-make-dataset sim/t2a_make_dataset_main.cpp)
  target_link_libraries(t2a-make-dataset PRIVATE track2act_sim)
endif()
