// track2act diffusion: beta schedules, respacing, DDPM / DDIM / DPM-Solver++ samplers over any denoiser (predict.hpp
// binds the DiT).
#pragma once

#include <track2act/diffusion/samplers.hpp>
#include <track2act/diffusion/schedule.hpp>
