# The track model's programs (README.md): tracks from two images, the paper's Δ of two tracks files, what a weights
# or tracks file holds.
t2a_add_example(t2a-predict t2a_predict.cpp)
t2a_add_example(t2a-eval-tracks t2a_eval_tracks.cpp)
t2a_add_example(t2a-inspect t2a_inspect.cpp)
