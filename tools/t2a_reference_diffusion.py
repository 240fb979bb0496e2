#!/usr/bin/python3
"""An independent PyTorch/NumPy implementation of the reference's IDDPM diffusion as used for sampling
(docs/design.md §3): beta schedules, the `space_timesteps` respacing rule, respaced betas from alpha-bar, and the
point-conditioned ancestral sampler with learned-range variance. Also DDIM (eta) and DPM-Solver++(2M) with the
same conditioning, as this library defines them (include/track2act/diffusion/samplers.hpp).

Like the reference, every schedule quantity is computed in float64 with NumPy and cast to the sample's dtype
when it is used (`_extract_into_tensor` does `.float()`), and all sample arithmetic happens in that dtype.
"""

import math

import numpy as np
import torch


# ---- schedules ------------------------------------------------------------------------------------------------

def linear_betas(num_steps):
    scale = 1000.0 / num_steps
    return np.linspace(scale * 0.0001, scale * 0.02, num_steps, dtype=np.float64)


def cosine_betas(num_steps, max_beta=0.999):
    def f(t):
        return math.cos((t + 0.008) / 1.008 * math.pi / 2) ** 2
    return np.array([min(1 - f((i + 1) / num_steps) / f(i / num_steps), max_beta) for i in range(num_steps)],
                    dtype=np.float64)


def space_timesteps(num_timesteps, section_counts):
    """The IDDPM rule: 'ddimN' (an integer stride giving exactly N steps) or comma-separated section counts."""
    if isinstance(section_counts, str):
        if section_counts.startswith("ddim"):
            want = int(section_counts[len("ddim"):])
            for stride in range(1, num_timesteps):
                if len(range(0, num_timesteps, stride)) == want:
                    return set(range(0, num_timesteps, stride))
            raise ValueError(f"cannot create exactly {want} steps with an integer stride")
        section_counts = [int(x) for x in section_counts.split(",")]
    size_per = num_timesteps // len(section_counts)
    extra = num_timesteps % len(section_counts)
    start = 0
    steps = []
    for i, count in enumerate(section_counts):
        size = size_per + (1 if i < extra else 0)
        if size < count:
            raise ValueError(f"cannot divide section of {size} steps into {count}")
        stride = 1 if count <= 1 else (size - 1) / (count - 1)
        cur = 0.0
        for _ in range(count):
            steps.append(start + round(cur))
            cur += stride
        start += size
    return set(steps)


class Diffusion:
    """Schedule quantities of a (possibly respaced) Gaussian diffusion, float64."""

    def __init__(self, betas, timestep_map=None):
        self.betas = np.asarray(betas, dtype=np.float64)
        n = len(self.betas)
        self.timestep_map = np.arange(n) if timestep_map is None else np.asarray(timestep_map)
        self.alphas = 1.0 - self.betas
        self.alphas_cumprod = np.cumprod(self.alphas)
        self.alphas_cumprod_prev = np.append(1.0, self.alphas_cumprod[:-1])
        self.alphas_cumprod_next = np.append(self.alphas_cumprod[1:], 0.0)
        self.sqrt_alphas_cumprod = np.sqrt(self.alphas_cumprod)
        self.sqrt_one_minus_alphas_cumprod = np.sqrt(1.0 - self.alphas_cumprod)
        self.sqrt_recip_alphas_cumprod = np.sqrt(1.0 / self.alphas_cumprod)
        self.sqrt_recipm1_alphas_cumprod = np.sqrt(1.0 / self.alphas_cumprod - 1)
        self.posterior_variance = self.betas * (1.0 - self.alphas_cumprod_prev) / (1.0 - self.alphas_cumprod)
        self.posterior_log_variance_clipped = np.log(np.append(self.posterior_variance[1],
                                                               self.posterior_variance[1:]))
        self.posterior_mean_coef1 = self.betas * np.sqrt(self.alphas_cumprod_prev) / (1.0 - self.alphas_cumprod)
        self.posterior_mean_coef2 = ((1.0 - self.alphas_cumprod_prev) * np.sqrt(self.alphas)
                                     / (1.0 - self.alphas_cumprod))

    @staticmethod
    def respaced(base_betas, spacing):
        base = Diffusion(base_betas)
        use = space_timesteps(len(base_betas), spacing)
        last = 1.0
        betas, tmap = [], []
        for i, ab in enumerate(base.alphas_cumprod):
            if i in use:
                betas.append(1 - ab / last)
                last = ab
                tmap.append(i)
        return Diffusion(np.array(betas), tmap)


# ---- samplers -------------------------------------------------------------------------------------------------

def _c(arr, i, dtype):
    return torch.tensor(float(arr[i]), dtype=torch.float64).to(dtype)


def _condition(x, points):
    x = x.clone()
    x[:, 0:2] = points
    return x


def ancestral_sample(model_fn, diff, points, initial, step_noise, variance="learned_range", clip=False):
    """points (B, 2, P) normalised; initial (B, C, P); step_noise (N, B, C, P) in sampling order.
    model_fn(x, t_original (B,)) -> (B, 2C or C, P). Returns the final x (B, C, P)."""
    dtype = initial.dtype
    C = initial.shape[1]
    x = _condition(initial, points)
    n = len(diff.betas)
    fixed_large = np.append(diff.posterior_variance[1], diff.betas[1:])
    for k, i in enumerate(reversed(range(n))):
        t = torch.full((x.shape[0],), float(diff.timestep_map[i]), dtype=torch.float32)
        out = model_fn(x, t).to(dtype)
        eps = out[:, :C]
        if variance == "learned_range":
            frac = (out[:, C:2 * C] + 1) / 2
            log_var = frac * _c(np.log(diff.betas), i, dtype) + (1 - frac) * _c(diff.posterior_log_variance_clipped, i, dtype)
        elif variance == "fixed_small":
            log_var = _c(diff.posterior_log_variance_clipped, i, dtype) * torch.ones_like(eps)
        else:
            log_var = _c(np.log(fixed_large), i, dtype) * torch.ones_like(eps)
        x0 = _c(diff.sqrt_recip_alphas_cumprod, i, dtype) * x - _c(diff.sqrt_recipm1_alphas_cumprod, i, dtype) * eps
        if clip:
            x0 = x0.clamp(-1, 1)
        mean = _c(diff.posterior_mean_coef1, i, dtype) * x0 + _c(diff.posterior_mean_coef2, i, dtype) * x
        noise = step_noise[k].to(dtype).clone()
        noise[:, 0:2] = 0
        if i != 0:
            x = mean + torch.exp(0.5 * log_var) * noise
        else:
            x = mean
        x = _condition(x, points)
    return x


def ddim_sample(model_fn, diff, points, initial, step_noise, eta=0.0, clip=False):
    dtype = initial.dtype
    C = initial.shape[1]
    x = _condition(initial, points)
    n = len(diff.betas)
    for k, i in enumerate(reversed(range(n))):
        t = torch.full((x.shape[0],), float(diff.timestep_map[i]), dtype=torch.float32)
        eps = model_fn(x, t).to(dtype)[:, :C]
        x0 = _c(diff.sqrt_recip_alphas_cumprod, i, dtype) * x - _c(diff.sqrt_recipm1_alphas_cumprod, i, dtype) * eps
        if clip:
            x0 = x0.clamp(-1, 1)
        eps = (_c(diff.sqrt_recip_alphas_cumprod, i, dtype) * x - x0) / _c(diff.sqrt_recipm1_alphas_cumprod, i, dtype)
        ab, abp = diff.alphas_cumprod[i], diff.alphas_cumprod_prev[i]
        sigma = eta * math.sqrt((1 - abp) / (1 - ab)) * math.sqrt(1 - ab / abp)
        mean = x0 * _c([math.sqrt(abp)], 0, dtype) + _c([math.sqrt(max(1 - abp - sigma ** 2, 0.0))], 0, dtype) * eps
        noise = step_noise[k].to(dtype).clone()
        noise[:, 0:2] = 0
        x = mean + _c([sigma], 0, dtype) * noise if i != 0 else mean
        x = _condition(x, points)
    return x


def dpmpp2m_sample(model_fn, diff, points, initial, clip=False, lower_order_final=True):
    """DPM-Solver++(2M) on the respaced grid: data prediction, first order at the first update and, with
    lower_order_final below 15 steps, at the last one (to alpha-bar_0); the last model call is at alpha-bar = 1
    and returns the x0 prediction. Deterministic: no step noise."""
    dtype = initial.dtype
    C = initial.shape[1]
    x = _condition(initial, points)
    n = len(diff.betas)
    prev_x0, prev_h = None, None
    for i in reversed(range(n)):
        t = torch.full((x.shape[0],), float(diff.timestep_map[i]), dtype=torch.float32)
        eps = model_fn(x, t).to(dtype)[:, :C]
        x0 = _c(diff.sqrt_recip_alphas_cumprod, i, dtype) * x - _c(diff.sqrt_recipm1_alphas_cumprod, i, dtype) * eps
        if clip:
            x0 = x0.clamp(-1, 1)
        ab_s, ab_t = diff.alphas_cumprod[i], diff.alphas_cumprod_prev[i]
        if i == 0:
            x = x0
        else:
            lam_s = 0.5 * math.log(ab_s / (1 - ab_s))
            lam_t = 0.5 * math.log(ab_t / (1 - ab_t))
            h = lam_t - lam_s
            if prev_x0 is None or (i == 1 and lower_order_final and n < 15):
                d = x0
            else:
                r = prev_h / h
                d = _c([1 + 0.5 / r], 0, dtype) * x0 - _c([0.5 / r], 0, dtype) * prev_x0
            cx = math.sqrt(1 - ab_t) / math.sqrt(1 - ab_s)
            cd = -math.sqrt(ab_t) * math.expm1(-h)
            x = _c([cx], 0, dtype) * x + _c([cd], 0, dtype) * d
            prev_x0, prev_h = x0, h
        x = _condition(x, points)
    return x
