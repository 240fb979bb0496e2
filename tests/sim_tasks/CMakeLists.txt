# Task and scene files of the simulated robot: reading and validation need no simulator, so these run in
# every build (the sanitizer build too), unlike tests/examples.
t2a_add_test(t2a_tests_sim_tasks test_task_files.cpp)
target_include_directories(t2a_tests_sim_tasks PRIVATE ${PROJECT_SOURCE_DIR}/examples/sim)
target_compile_definitions(t2a_tests_sim_tasks PRIVATE T2A_TASK_DIR="${PROJECT_SOURCE_DIR}/examples/sim/tasks"
                                                       T2A_TASK_3D_DIR="${PROJECT_SOURCE_DIR}/examples/sim/tasks_3d")
