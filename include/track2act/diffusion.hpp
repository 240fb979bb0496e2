// track2act diffusion: beta schedules, respacing, DDPM / DDIM / DPM-Solver++ samplers and the DiT as their denoiser.
#pragma once

#include <track2act/diffusion/schedule.hpp>
#include <track2act/diffusion/samplers.hpp>
#include <track2act/diffusion/dit_model.hpp>
