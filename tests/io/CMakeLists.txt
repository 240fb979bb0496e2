t2a_add_test(t2a_tests_io test_safetensors.cpp test_safetensors_interop.cpp test_tracks_io.cpp test_image.cpp test_overlay.cpp
             test_json_fields.cpp)
