# Bicubic resize against Pillow, the TrackPredictor and the t2a-predict command line on the small reference DiT
# (tests/data/nn/dit_small.safetensors) with a generated full-width encoder; change-focused query points; the
# point-feature extension against tools/make_point_feature_reference.py; goal alignment on a ray-cast scene; the
# endpoint refinement against synthetic ground truth (sub-pixel shifts, two objects, the border, the search radius);
# the region stage on plain squares.
t2a_add_test(t2a_tests_predict test_resize.cpp test_predictor.cpp test_metric.cpp test_query_points.cpp
             test_point_features.cpp test_endpoint_refinement.cpp test_refinement_ground_truth.cpp test_region_refinement.cpp
             test_goal_alignment.cpp)
if(TRACK2ACT_BUILD_EXAMPLES)
  target_compile_definitions(t2a_tests_predict PRIVATE T2A_PREDICT_EXE="$<TARGET_FILE:t2a-predict>"
                                                      T2A_EVAL_TRACKS_EXE="$<TARGET_FILE:t2a-eval-tracks>")
  add_dependencies(t2a_tests_predict t2a-predict t2a-eval-tracks)
endif()
