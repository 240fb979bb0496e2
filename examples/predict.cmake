# t2a-predict: tracks from an initial and a goal image with a Track2Act checkpoint (safetensors).
t2a_add_example(t2a-predict ${CMAKE_CURRENT_LIST_DIR}/t2a_predict.cpp)
