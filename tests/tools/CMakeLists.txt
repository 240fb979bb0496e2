# The Python tools (tools/): the dataset reader's refusals, train_tracks.py's moving-point loss weights,
# train_residual.py's point features from --init, interpolate_weights.py, and
# data-parallel training under torchrun. All run with Debian's /usr/bin/python3 and skip (exit 77) what its
# packages lack: numpy, torch with gloo. No C++ runs here, so a sanitizer build leaves them out (they ran in the
# plain build).
if(TRACK2ACT_SANITIZE)
  return()
endif()
if(EXISTS /usr/bin/python3)
  add_test(NAME tools_dataset_validation
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_dataset_validation.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(tools_dataset_validation PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
if(EXISTS /usr/bin/python3)
  add_test(NAME tools_moving_weight
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_moving_weight.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(tools_moving_weight PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
if(EXISTS /usr/bin/python3)
  add_test(NAME tools_policy_point_features
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_policy_point_features.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(tools_policy_point_features PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
if(EXISTS /usr/bin/python3)
  add_test(NAME tools_interpolate_weights
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_interpolate_weights.py ${PROJECT_SOURCE_DIR})
  set_tests_properties(tools_interpolate_weights PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
add_test(NAME tools_ddp COMMAND /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/test_ddp.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(tools_ddp PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
