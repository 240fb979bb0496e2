# t2a-predict: tracks from an initial and a goal image with a Track2Act checkpoint (safetensors).
t2a_add_example(t2a-predict ${CMAKE_CURRENT_LIST_DIR}/t2a_predict.cpp)
# t2a-eval-tracks PRED.json GT.json: the paper's track metric Δ.
t2a_add_example(t2a-eval-tracks ${CMAKE_CURRENT_LIST_DIR}/t2a_eval_tracks.cpp)
