# Tests of the simulated robot (MuJoCo + headless EGL), which lives under examples/sim.
include(${PROJECT_SOURCE_DIR}/examples/sim/sim.cmake)
t2a_add_test(t2a_tests_sim test_sim.cpp)
target_link_libraries(t2a_tests_sim PRIVATE track2act_sim)
target_compile_definitions(t2a_tests_sim PRIVATE T2A_TASK_DIR="${PROJECT_SOURCE_DIR}/examples/sim/tasks")
# The full pipeline on the simulated robot: expert, oracle tracks, the shipped track model, untrained residual policy.
t2a_add_test(t2a_tests_pipeline test_pipeline.cpp)
target_link_libraries(t2a_tests_pipeline PRIVATE track2act_sim)
target_compile_definitions(t2a_tests_pipeline PRIVATE T2A_TASK_DIR="${PROJECT_SOURCE_DIR}/examples/sim/tasks"
                                                      T2A_TASK_3D_DIR="${PROJECT_SOURCE_DIR}/examples/sim/tasks_3d"
                                                      T2A_MODELS_DIR="${PROJECT_SOURCE_DIR}/models")
# t2a-run and t2a-eval end to end (with the untrained weights in tests/data/models) and their bad input.
if(TRACK2ACT_BUILD_EXAMPLES)
  add_test(NAME examples_run_cli
           COMMAND /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/test_run_cli.sh ${PROJECT_SOURCE_DIR} $<TARGET_FILE:t2a-run>
                   $<TARGET_FILE:t2a-eval> ${CMAKE_CURRENT_BINARY_DIR}/run_cli)
  set_tests_properties(examples_run_cli PROPERTIES TIMEOUT 600)
  # The programs that tools/*.sh and the docs run from build/examples/ are there.
  add_test(NAME examples_program_paths
           COMMAND /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/test_program_paths.sh ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
  # The README's simulated-robot program, cut out of README.md (between <!-- readme_episode --> markers), built and
  # run against t2a-run's output for the same episode.
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS "${PROJECT_SOURCE_DIR}/README.md")
  file(READ "${PROJECT_SOURCE_DIR}/README.md" t2a_readme)
  set(t2a_open "<!-- readme_episode -->\n```cpp\n")
  string(FIND "${t2a_readme}" "${t2a_open}" t2a_begin)
  string(FIND "${t2a_readme}" "```\n<!-- /readme_episode -->" t2a_end)
  if(t2a_begin LESS 0 OR t2a_end LESS t2a_begin)
    message(FATAL_ERROR "README.md: no ```cpp block between <!-- readme_episode --> and <!-- /readme_episode -->")
  endif()
  string(LENGTH "${t2a_open}" t2a_open_length)
  math(EXPR t2a_begin "${t2a_begin} + ${t2a_open_length}")
  math(EXPR t2a_length "${t2a_end} - ${t2a_begin}")
  string(SUBSTRING "${t2a_readme}" ${t2a_begin} ${t2a_length} t2a_snippet)
  file(WRITE "${CMAKE_CURRENT_BINARY_DIR}/readme_episode.cpp.new" "${t2a_snippet}")
  configure_file("${CMAKE_CURRENT_BINARY_DIR}/readme_episode.cpp.new" "${CMAKE_CURRENT_BINARY_DIR}/readme_episode.cpp"
                 COPYONLY)
  add_executable(t2a_readme_episode "${CMAKE_CURRENT_BINARY_DIR}/readme_episode.cpp")
  target_link_libraries(t2a_readme_episode PRIVATE track2act_sim track2act_dev_flags)
  add_test(NAME examples_readme_episode
           COMMAND /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/test_readme_episode.sh ${PROJECT_SOURCE_DIR}
                   $<TARGET_FILE:t2a_readme_episode> $<TARGET_FILE:t2a-run> ${CMAKE_CURRENT_BINARY_DIR}/readme_episode)
  set_tests_properties(examples_readme_episode PROPERTIES TIMEOUT 300)
endif()
# t2a-make-dataset's training data: shard format, ground-truth tracks, determinism, held-out split, residual labels.
t2a_add_test(t2a_tests_dataset test_dataset.cpp)
target_link_libraries(t2a_tests_dataset PRIVATE track2act_sim)
target_compile_definitions(t2a_tests_dataset PRIVATE T2A_TASK_DIR="${PROJECT_SOURCE_DIR}/examples/sim/tasks")
if(TRACK2ACT_BUILD_EXAMPLES)
  add_test(NAME examples_make_dataset_usage
           COMMAND /bin/sh -c "\"$0\" --bogus; a=$?; \"$0\"; b=$?; \"$0\" --out /dev/null/x --grid-fraction 1.5; c=$?; \"$0\" --out /dev/null/x --track-samples 1 --demo-episodes 0; d=$?; \"$0\" --out /dev/null/x --demonstrator human; e=$?; \"$0\" --out /dev/null/x --track-scale 1.2,0.5; f=$?; \"$0\" --out /dev/null/x --exact-fraction 2; g=$?; \"$0\" --out /dev/null/x --predicted-fraction 0.5; h=$?; \"$0\" --out /dev/null/x --demo-track-weights m.safetensors --demo-sampler euler:5; i=$?; \"$0\" --out /dev/null/x --track-samples 0 --demo-track-weights /nonexistent.safetensors; j=$?; \"$0\" --out /dev/null/x --refine everything; k=$?; \"$0\" --out /dev/null/x --vary textures=2; l=$?; echo \"exit codes $a $b $c $d $e $f $g $h $i $j $k $l, expected 2 2 2 1 2 2 2 2 2 1 2 2\"; test $a -eq 2 -a $b -eq 2 -a $c -eq 2 -a $d -eq 1 -a $e -eq 2 -a $f -eq 2 -a $g -eq 2 -a $h -eq 2 -a $i -eq 2 -a $j -eq 1 -a $k -eq 2 -a $l -eq 2"
                   $<TARGET_FILE:t2a-make-dataset>)
endif()
# Scene and sensor variation: parsing, seeded streams, each factor's effect, an episode under all of them.
t2a_add_test(t2a_tests_variation test_variation.cpp)
target_link_libraries(t2a_tests_variation PRIVATE track2act_sim)
target_compile_definitions(t2a_tests_variation PRIVATE T2A_TASK_DIR="${PROJECT_SOURCE_DIR}/examples/sim/tasks")
