# The simulated robot's programs (README.md) over the track2act_sim library (sim.cmake: MuJoCo, headless EGL).
include(${CMAKE_CURRENT_SOURCE_DIR}/sim.cmake)
set(t2a_task_dir "${CMAKE_CURRENT_SOURCE_DIR}/tasks")
t2a_add_example(t2a-sim t2a_sim_main.cpp)  # every task's start, goal and exact tracks
t2a_add_example(t2a-run t2a_run_main.cpp)  # one episode of the full pipeline
t2a_add_example(t2a-eval t2a_eval_main.cpp)  # the success tables (or Δ) over every task
t2a_add_example(t2a-make-dataset t2a_make_dataset_main.cpp)  # training data
foreach(program t2a-sim t2a-run t2a-eval t2a-make-dataset)
  target_link_libraries(${program} PRIVATE track2act_sim)
endforeach()
target_compile_definitions(t2a-sim PRIVATE T2A_DEFAULT_TASK_DIR="${t2a_task_dir}")
target_compile_definitions(t2a-eval PRIVATE T2A_DEFAULT_TASK_DIR="${t2a_task_dir}")
