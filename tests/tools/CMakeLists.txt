# The Python tools (tools/): the dataset reader's refusals, train_tracks.py's moving-point loss weights and colour
# augmentation,
# train_residual.py's point features from --init, interpolate_weights.py, the shipped models' metadata (no
# machine's paths; set_model_metadata.py, standard library only, so it runs in CI), and
# data-parallel training under torchrun. All run with Debian's /usr/bin/python3 and skip (exit 77) what its
# packages lack: numpy, torch with gloo. No C++ runs here, so a sanitizer build leaves them out (they ran in the
# plain build).
if(TRACK2ACT_SANITIZE)
  return()
endif()
if(EXISTS /usr/bin/python3)
  foreach(name dataset_validation moving_weight color_augment policy_point_features interpolate_weights
               model_metadata)
    add_test(NAME tools_${name}
             COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_${name}.py ${PROJECT_SOURCE_DIR})
    set_tests_properties(tools_${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
  endforeach()
endif()
add_test(NAME tools_ddp COMMAND /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/test_ddp.sh ${PROJECT_SOURCE_DIR})
set_tests_properties(tools_ddp PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
