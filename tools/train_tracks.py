#!/usr/bin/python3
r"""Trains a small Track2Act track model (docs/design.md §3 TrackDiT + ResNet18-GN encoder) on a t2a-make-dataset folder
and writes safetensors that the C++ TrackPredictor loads (t2a-predict, t2a-run, t2a-eval).

Reproduce (the defaults: ~35 minutes on 2 CPU cores, Debian python3-torch):

  /usr/bin/python3 tools/train_tracks.py --data DATASET --out track_small.safetensors --metrics track_metrics.json \
      --minutes 35 --threads 1 --eval 32

Measured speed of the defaults (batch 16, 200 points, 2-core AMD EPYC VM shared with compiler jobs, load ~4):
~25 samples/s at --threads 1, 5-8 samples/s at --threads 2 (the two OpenMP threads contend with the other jobs);
not measured on an idle machine, where 2 threads may help. 35 min at 1 thread is ~50k samples (~3300 steps).

Self-test on a tiny synthetic dataset (same format, written to /tmp):

  /usr/bin/python3 tools/train_tracks.py --synthetic /tmp/t2a_synth --out /tmp/track.safetensors --minutes 1 \
      --threads 1 --eval 4

On a GPU, and data-parallel over several processes (torchrun, one rank per GPU, NCCL; or CPU ranks, gloo):

  /usr/bin/python3 tools/train_tracks.py --data DATASET --out track.safetensors --device cuda --minutes 35 --eval 32
  torchrun --standalone --nproc_per_node 4 tools/train_tracks.py --data DATASET --out track.safetensors \
      --device cuda --minutes 35 --eval 32          # 4 GPUs: rank r on cuda:r (its LOCAL_RANK)

Under torchrun every rank draws its own batches (--batch is per rank, so a step sees K x --batch samples; --lr is
not scaled), DistributedDataParallel averages the gradients and the EMA stays identical on every rank; rank 0 alone
logs, writes --out and --metrics and runs --eval (metadata train_ranks = K; train_samples counts every rank's).
--minutes is rank 0's clock: it tells the other ranks to stop after the same step. Rank 0 draws the batches of a
single-process run with the same --seed (rank r: seed + 1000 r). The file is float32 from the CPU whatever the
device, and a run without torchrun on the CPU is what it always was (the commands above reproduce the shipped
models); GPU and multi-rank runs are not bit-identical to them. With Debian's torch 1.13 under Python 3.11 torchrun
needs `--redirects 1 --tee 1` (its default "0" fails there: AttributeError 'NoneType' object has no attribute
'get'); `/usr/bin/python3 -m torch.distributed.run` is the same launcher. tests/tools/test_ddp.sh runs 2 CPU ranks.

Model: t2a_reference_model.TrackDiT (names and metadata as the C++ loader expects), default hidden 128, depth 4,
4 heads, H = 8, learn_sigma, ResNet18GN(width=16) (embedding 128 per image, y_dim 256), no position embedding (so
any number of points P works; training uses random subsets of --points points per sample, the C++ side predicts 400).
--point-features layer2,layer3,layer4 (this library's extension, metadata point_features): the encoder's maps of the
start and goal images at those stages are sampled bilinearly at every query point and projected onto its token, so
each point sees the image where it lies (t2a_reference_model.TrackDiT.embed_points; C++ nn/point_features.hpp).
With --init from a model without them, the new projection starts at zero (the loaded model's function).
--correlation layer2,layer3 (metadata correlation): each query point's start-image feature at those stages is
compared with every cell of the goal image's map (cosine, a learned scale per stage, softmax over the cells) and the
distributions are projected onto its token, so each point sees where its look went (t2a_reference_model.
correlation_distribution; C++ nn/point_features.hpp). With --init the projection starts at zero, the scales at 10.

Inputs exactly as the C++ side prepares them: images float 0..255, planar (N, 3, 128, 128), no mean/std; tracks in
128-px pixels, model layout (2H, P) with channel 2t + k. Channels 0 and 1 (step 0 = the query points) are normalised
n = 2 (u - lo) / (hi - lo) - 1 with (lo, hi) = (0, 96). Steps t >= 1 (--targets): "absolute" normalises them the
same way (the reference); "displacement" stores (u_t - u_0) / --displacement-scale, so a static point is 0 and the
denoiser need not reproduce its query coordinate to the pixel (metadata track_steps / displacement_scale; the C++
TrackPredictor reads them, StepEncoding). Point conditioning as the reference sampler: channels 0 and 1 are given:
they are reset to the clean values in x_t and excluded from the loss. --data takes several folders (concatenated).

Objective (chosen: the reference's, IDDPM / DiT "hybrid"): linear betas 1e-4..0.02, 1000 steps, t uniform;
loss = MSE(eps_hat, eps) + L_vlb, where L_vlb is the KL (in bits) between the true posterior q(x_{t-1} | x_t, x_0)
and the model's Gaussian with the model mean from a *detached* eps_hat and learned-range variance
log s2 = f log beta_t + (1 - f) log sigma~2_t(clipped), f = (v + 1) / 2 (at t = 0 the discretised Gaussian decoder
NLL of IDDPM); both averaged over channels 2..2H-1 and points. So learn_sigma = true, and the C++ DDPM sampler's
default VarianceType::LearnedRange applies (DDIM / DPM-Solver++ use only eps). Metadata records objective and
variance.

Training: the loop shared with train_residual.py (t2a_training.train_loop: AdamW at --lr with --warmup steps of
linear warm-up, gradient clipping 1.0, an EMA of the weights at --ema); the EMA weights are exported (float32). Augmentation: the point subsets and, with
--color-augment S, one colour change per sample applied alike to its start and goal images (a random order of the
RGB channels, then a gain in [1 - S, 1 + S]): the object's colour then says nothing, the change between the two
images does (the evaluation's G and TG objects have colours and kinds the data lacks).
`--eval N` samples N held-in (training) and N held-out examples with DDIM-20 (t2a_reference_diffusion.ddim_sample,
400 points, seeded) and reports the track metric Delta (mean over x = 1..10 px and t = 1..H-1 of the fraction of
points within x px, in 128-px pixels) of the model and of the no-motion baseline.

The C++ TrackPredictor loads the exported file (tests/predict checks its runs against t2a_reference_diffusion). The
shipped models' commands are in models/README.md, their measured figures in docs/results.md.
"""

import argparse
import json
import math
import os
import sys
import time

# Thread counts must be fixed before torch / numpy start their pools.
_threads = "1"
for _i, _a in enumerate(sys.argv):
    if _a == "--threads" and _i + 1 < len(sys.argv):
        _threads = sys.argv[_i + 1]
    elif _a.startswith("--threads="):
        _threads = _a.split("=", 1)[1]
for _k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_k] = _threads
os.environ["OPENBLAS_NUM_THREADS"] = "1"  # torch uses its own (OpenMP) pool; OpenBLAS' pool would spin against it

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn as nn  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import t2a_dataset as ds  # noqa: E402
import t2a_parallel as tp  # noqa: E402
import t2a_reference_diffusion as rdiff  # noqa: E402
import t2a_reference_model as ref  # noqa: E402
import t2a_training  # noqa: E402


# ---- model ---------------------------------------------------------------------------------------------------

def dit_initialize(model):
    """DiT's initialisation: xavier Linear layers (outside the encoder), N(0, 0.02) timestep MLP and y embedder,
    zero adaLN modulation and zero final linear (the untrained model predicts eps = 0, v = 0)."""
    for name, m in model.named_modules():
        if name.startswith("vision_encoder"):
            continue
        if isinstance(m, nn.Linear):
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)
    nn.init.normal_(model.t_embedder.mlp[0].weight, std=0.02)
    nn.init.normal_(model.t_embedder.mlp[2].weight, std=0.02)
    nn.init.normal_(model.y_embedder.weight, std=0.02)
    for block in model.blocks:
        nn.init.zeros_(block.adaLN_modulation[1].weight)
        nn.init.zeros_(block.adaLN_modulation[1].bias)
    nn.init.zeros_(model.final_layer.adaLN_modulation[1].weight)
    nn.init.zeros_(model.final_layer.adaLN_modulation[1].bias)
    nn.init.zeros_(model.final_layer.linear.weight)
    nn.init.zeros_(model.final_layer.linear.bias)


# ---- diffusion loss (IDDPM hybrid) ---------------------------------------------------------------------------

class Schedule:
    def __init__(self, num_steps=1000):
        d = rdiff.Diffusion(rdiff.linear_betas(num_steps))
        f = lambda a: torch.tensor(a, dtype=torch.float32)  # noqa: E731
        self.T = num_steps
        self.sqrt_ab = f(d.sqrt_alphas_cumprod)
        self.sqrt_1mab = f(d.sqrt_one_minus_alphas_cumprod)
        self.sqrt_recip_ab = f(d.sqrt_recip_alphas_cumprod)
        self.sqrt_recipm1_ab = f(d.sqrt_recipm1_alphas_cumprod)
        self.coef1 = f(d.posterior_mean_coef1)
        self.coef2 = f(d.posterior_mean_coef2)
        self.post_logvar = f(d.posterior_log_variance_clipped)
        self.log_betas = f(np.log(d.betas))

    def to(self, device):
        for k, v in vars(self).items():
            if torch.is_tensor(v):
                setattr(self, k, v.to(device))
        return self


def _normal_kl(mean1, logvar1, mean2, logvar2):
    return 0.5 * (-1.0 + logvar2 - logvar1 + torch.exp(logvar1 - logvar2) + (mean1 - mean2) ** 2 * torch.exp(-logvar2))


def _approx_std_normal_cdf(x):
    return 0.5 * (1.0 + torch.tanh(math.sqrt(2.0 / math.pi) * (x + 0.044715 * x ** 3)))


def _discretized_gaussian_log_likelihood(x, means, log_scales):
    centered = x - means
    inv_stdv = torch.exp(-log_scales)
    cdf_plus = _approx_std_normal_cdf(inv_stdv * (centered + 1.0 / 255.0))
    cdf_min = _approx_std_normal_cdf(inv_stdv * (centered - 1.0 / 255.0))
    log_cdf_plus = torch.log(cdf_plus.clamp(min=1e-12))
    log_one_minus_cdf_min = torch.log((1.0 - cdf_min).clamp(min=1e-12))
    cdf_delta = cdf_plus - cdf_min
    return torch.where(x < -0.999, log_cdf_plus,
                       torch.where(x > 0.999, log_one_minus_cdf_min, torch.log(cdf_delta.clamp(min=1e-12))))


def draw_noise(sch, shape, gen):
    """The diffusion steps t (B,) and the noise (B, C, P) of a batch, from the CPU generator gen (so a run draws
    the same numbers on every device)."""
    t = torch.randint(0, sch.T, (shape[0],), generator=gen)
    return t, torch.randn(shape, generator=gen)


def point_average(per_point, weight):
    """(B, P) per-point losses -> (B,): their mean, or their weighted mean for weights (B, P)."""
    if weight is None:
        return per_point.mean(dim=1)
    return (per_point * weight).sum(dim=1) / weight.sum(dim=1)


def moving_point_weights(tracks_px, weight, moving_px=2.0):
    """--moving-weight: (B, P, H, 2) tracks in 128-px pixels -> (B, P) loss weights, 1 + weight for points whose
    final displacement is at least moving_px (the evaluation's moving points), 1 for the others; None for 0."""
    if weight <= 0:
        return None
    d = np.linalg.norm(tracks_px[:, :, -1] - tracks_px[:, :, 0], axis=-1)
    return torch.from_numpy((1.0 + weight * (d >= moving_px)).astype(np.float32))


def color_augment(initial_u8, goal_u8, rng, strength):
    """--color-augment: (B, 128, 128, 3) uint8 start and goal images -> new arrays, each sample's pair with one
    random channel order and one gain in [1 - strength, 1 + strength] (rounded, clipped to 0..255); strength 0
    returns the inputs unchanged. The same change on both images keeps what moved between them."""
    if strength <= 0:
        return initial_u8, goal_u8
    B = initial_u8.shape[0]
    order = np.argsort(rng.random((B, 3)), axis=1)
    gain = (1.0 + strength * (2.0 * rng.random(B) - 1.0)).astype(np.float32)[:, None, None, None]

    def apply(u8):
        permuted = np.take_along_axis(u8, order[:, None, None, :], axis=3).astype(np.float32)
        return np.clip(np.rint(permuted * gain), 0, 255).astype(np.uint8)

    return apply(initial_u8), apply(goal_u8)


def diffusion_loss(model, sch, x0, z, t, noise, extras=None, point_weight=None):
    """x0 (B, C, P) normalised clean tracks, z (B, y_dim) image embeddings, t (B,) steps and noise (B, C, P) of
    draw_noise, extras the extensions' token inputs of condition() (point features, image tokens), point_weight
    (B, P) or None (moving_point_weights) -> (loss, mse, vb) scalar tensors (mse and vb detached, for the log)."""
    B, C, P = x0.shape
    e = lambda a: a[t].view(B, 1, 1)  # noqa: E731
    xt = e(sch.sqrt_ab) * x0 + e(sch.sqrt_1mab) * noise
    xt = torch.cat([x0[:, :2], xt[:, 2:]], dim=1)  # point conditioning: step 0 is given
    out = model(xt, t.float(), z, **(extras or {}))
    eps, v = out[:, :C], out[:, C:]
    mse = point_average(((eps[:, 2:] - noise[:, 2:]) ** 2).mean(dim=1), point_weight)
    # VLB with the mean from the detached eps (only the variance learns from it), as IDDPM's hybrid loss.
    frac = (v + 1) / 2
    model_logvar = frac * e(sch.log_betas) + (1 - frac) * e(sch.post_logvar)
    eps_d = eps.detach()
    x0_hat = e(sch.sqrt_recip_ab) * xt - e(sch.sqrt_recipm1_ab) * eps_d
    model_mean = e(sch.coef1) * x0_hat + e(sch.coef2) * xt
    true_mean = e(sch.coef1) * x0 + e(sch.coef2) * xt
    true_logvar = e(sch.post_logvar)
    kl = point_average(_normal_kl(true_mean, true_logvar, model_mean, model_logvar)[:, 2:].mean(dim=1),
                       point_weight) / math.log(2.0)
    nll = -point_average(_discretized_gaussian_log_likelihood(x0, model_mean, 0.5 * model_logvar)[:, 2:].mean(dim=1),
                         point_weight)
    nll = nll / math.log(2.0)
    vb = torch.where(t == 0, nll, kl)
    return (mse + vb).mean(), mse.mean().detach(), vb.mean().detach()


class TrackLoss(nn.Module):
    """One training forward: the conditioning (encoder, extensions), the denoiser and the loss. Under torchrun
    DDP wraps this module, so every parameter that trains is used inside the forward whose backward it hooks."""

    def __init__(self, model, sch):
        super().__init__()
        self.model = model
        self.sch = sch

    def forward(self, initial, goal, query, x0, t, noise, point_weight=None):
        z, extras = condition(self.model, initial, goal, query)
        return diffusion_loss(self.model, self.sch, x0, z, t, noise, extras, point_weight)


# ---- data ----------------------------------------------------------------------------------------------------

def images_to_model(u8):
    """(B, 128, 128, 3) uint8 numpy -> (B, 3, 128, 128) float 0..255 (planar), like the C++ to_planar_float."""
    return torch.from_numpy(u8).permute(0, 3, 1, 2).float()


def condition_inputs(initial_u8, goal_u8, tracks_px, device):
    """The conditioning inputs on device: the start and goal images (B, 3, 128, 128) and the tracks' queries
    (step 0, 128-px pixels) (B, P, 2)."""
    query = torch.from_numpy(np.ascontiguousarray(tracks_px[:, :, 0], dtype=np.float32))
    return images_to_model(initial_u8).to(device), images_to_model(goal_u8).to(device), query.to(device)


def condition(model, initial, goal, query):
    """Image embedding z (B, y_dim) and the extensions' token inputs as forward's keyword arguments (point-feature
    offsets at the queries, image tokens); {} for the reference architecture."""
    if not model.map_stages():
        return model.encode(initial, goal), {}
    z, maps = model.encode_with_maps(initial, goal)
    return z, model.extras(maps, query)


class Encoding:
    """How tracks in 128-px pixels become model channels (C++: TrackPredictor's CoordinateNormalization and
    StepEncoding). Channels 0, 1 (the queries) are always n = 2 (u - lo) / (hi - lo) - 1. Steps t >= 1 are
    'absolute' (the reference: normalised the same way) or 'displacement' ((u_t - u_0) / scale: static points are 0,
    so the denoiser need not copy its query, and the motion is scaled to about unit size)."""

    def __init__(self, lo, hi, steps="absolute", scale=1.0):
        if steps not in ("absolute", "displacement"):
            raise ValueError(f"unknown step encoding {steps!r}")
        self.lo, self.hi, self.steps, self.scale = lo, hi, steps, scale

    def encode(self, tracks_px):
        """(B, P, H, 2) pixels -> (B, 2H, P) (channel 2t + k)."""
        t = torch.from_numpy(np.ascontiguousarray(tracks_px, dtype=np.float32))
        n = 2.0 * (t - self.lo) / (self.hi - self.lo) - 1.0
        if self.steps == "displacement":
            n = torch.cat([n[:, :, :1], (t[:, :, 1:] - t[:, :, :1]) / self.scale], dim=2)
        B, P, H, _ = n.shape
        return n.reshape(B, P, 2 * H).transpose(1, 2).contiguous()

    def decode(self, x):
        """(B, 2H, P) -> (B, P, H, 2) pixels; step 0 from channels 0, 1."""
        B, C, P = x.shape
        n = x.transpose(1, 2).reshape(B, P, C // 2, 2)
        q = (n[:, :, :1] + 1.0) * 0.5 * (self.hi - self.lo) + self.lo
        if self.steps == "displacement":
            rest = q + self.scale * n[:, :, 1:]
        else:
            rest = (n[:, :, 1:] + 1.0) * 0.5 * (self.hi - self.lo) + self.lo
        return torch.cat([q, rest], dim=2)

    def metadata(self):
        m = {"coord_lo": repr(float(self.lo)), "coord_hi": repr(float(self.hi)), "track_steps": self.steps}
        if self.steps == "displacement":
            m["displacement_scale"] = repr(float(self.scale))
        return m


def load_datasets(folders):
    """Several t2a-make-dataset folders concatenated (they must agree on P and H)."""
    parts = [ds.load_tracks(f) for f in folders]
    shapes = {d["tracks"].shape[1:] for d in parts}
    if len(shapes) > 1:
        raise ds.DatasetError(f"datasets disagree on (P, H, 2): {sorted(shapes)}")
    return {k: np.concatenate([d[k] for d in parts], axis=0) for k in parts[0]}


def split_indices(n, holdout, seed):
    rng = np.random.default_rng(seed + 12345)
    perm = rng.permutation(n)
    k = int(round(n * holdout))
    k = min(max(k, 1 if n > 1 and holdout > 0 else 0), n - 1)
    return np.sort(perm[k:]), np.sort(perm[:k])


# ---- evaluation ----------------------------------------------------------------------------------------------

def track_delta(pred, gt, mask=None):
    """pred, gt (N, P, H, 2) pixels -> Delta (mean over x = 1..10, t = 1..H-1 of the fraction within x px), over the
    points where `mask` (N, P) is true (all by default)."""
    d = np.sqrt(((pred[:, :, 1:] - gt[:, :, 1:]) ** 2).sum(-1))
    d = np.where(np.isfinite(d), d, np.inf)
    if mask is not None:
        d = d[mask]
    return float(np.mean([np.mean(d < x) for x in range(1, 11)])) if d.size else float("nan")


MOVING_PX = 2.0  # a point "moves" when its true final displacement is at least this (as t2a-eval --delta)


@torch.no_grad()
def evaluate(model, data, idx, enc, seed, device, steps=20, batch=8):
    if len(idx) == 0:
        return None
    model.eval()
    diff = rdiff.Diffusion.respaced(rdiff.linear_betas(1000), f"ddim{steps}")
    gen = torch.Generator().manual_seed(seed)
    preds = []
    for s in range(0, len(idx), batch):
        b = idx[s:s + batch]
        z, extras = condition(model, *condition_inputs(data["initial"][b], data["goal"][b], data["tracks"][b], device))
        x0 = enc.encode(data["tracks"][b])
        B, C, P = x0.shape
        init = torch.randn((B, C, P), generator=gen)
        noise = torch.zeros((steps, B, C, P))
        # The sampler's arithmetic runs on the CPU (as the reference), the network on the device.
        denoise = lambda xx, tt: model(xx.to(device), tt.to(device), z, **extras).cpu()  # noqa: E731
        x = rdiff.ddim_sample(denoise, diff, x0[:, :2], init, noise, eta=0.0)
        preds.append(enc.decode(x).numpy())
    pred = np.concatenate(preds)
    gt = data["tracks"][idx]
    still = np.repeat(gt[:, :, :1], gt.shape[2], axis=2)
    model.train()
    moving = np.sqrt(((gt[:, :, -1] - gt[:, :, 0]) ** 2).sum(-1)) >= MOVING_PX
    return {"samples": int(len(idx)), "delta": track_delta(pred, gt), "delta_no_motion": track_delta(still, gt),
            "moving_points": int(moving.sum()), "delta_moving": track_delta(pred, gt, moving),
            "delta_moving_no_motion": track_delta(still, gt, moving),
            "mean_endpoint_error_px": float(np.mean(np.sqrt(((pred[:, :, -1] - gt[:, :, -1]) ** 2).sum(-1)))),
            "mean_endpoint_error_no_motion_px": float(np.mean(np.sqrt(((still[:, :, -1] - gt[:, :, -1]) ** 2).sum(-1))))}


# ---- main ----------------------------------------------------------------------------------------------------

def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", nargs="+", help="dataset folder(s) (manifest.json + shards), concatenated")
    p.add_argument("--synthetic", metavar="DIR", help="write a tiny synthetic dataset to DIR and train on it")
    p.add_argument("--out", required=True, help="safetensors file to write (EMA weights, float32)")
    p.add_argument("--metrics", help="metrics JSON to write (default: OUT with .json)")
    p.add_argument("--minutes", type=float, default=35.0, help="time budget; stops and exports when reached")
    p.add_argument("--max-steps", type=int, default=0, help="stop after this many optimiser steps (0: no limit)")
    p.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (also OMP_NUM_THREADS)")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--warmup", type=int, default=0, help="linear learning-rate warm-up over this many steps")
    p.add_argument("--init", metavar="WEIGHTS", help="start from a file this script wrote (its EMA weights)")
    p.add_argument("--ema", type=float, default=0.999)
    p.add_argument("--points", type=int, default=200, help="random points per training sample (0 or >= P: all)")
    p.add_argument("--hidden", type=int, default=128)
    p.add_argument("--depth", type=int, default=4)
    p.add_argument("--heads", type=int, default=4)
    p.add_argument("--encoder-width", type=int, default=16)
    p.add_argument("--encoder-grid", type=int, default=1,
                   help="average-pool the encoder's last feature map to G x G cells (1: the reference's global pool)")
    p.add_argument("--point-features", default="", metavar="STAGES",
                   help="comma list of encoder stages (layer1..layer4) whose maps of both images are sampled at "
                        "each query point and added to its token (metadata point_features; default: none, the "
                        "reference architecture)")
    p.add_argument("--correlation", default="", metavar="STAGES",
                   help="comma list of encoder stages whose goal-image cells each query point's start-image feature "
                        "is compared with; the softmax over the cells is added to its token (metadata correlation; "
                        "default: none)")
    p.add_argument("--context-tokens", default="", metavar="STAGE",
                   help="an encoder stage (layer1..layer4) whose maps of both images become extra DiT tokens that "
                        "the point tokens attend to (metadata context_tokens; default: none)")
    p.add_argument("--coord-lo", type=float, default=0.0)
    p.add_argument("--coord-hi", type=float, default=96.0)
    p.add_argument("--targets", choices=("absolute", "displacement"), default="absolute",
                   help="steps t >= 1 as normalised absolute coordinates (the reference) or as displacements from "
                        "the query divided by --displacement-scale")
    p.add_argument("--displacement-scale", type=float, default=16.0, help="128-px pixels per unit (displacement)")
    p.add_argument("--moving-weight", type=float, default=0.0, metavar="W",
                   help="loss weight 1 + W for points that move at least 2 px (default 0: every point alike)")
    p.add_argument("--color-augment", type=float, default=0.0, metavar="S",
                   help="per sample, shuffle the RGB channels of its start and goal images alike and scale them by "
                        "a gain in [1 - S, 1 + S] (default 0: no change)")
    p.add_argument("--holdout", type=float, default=0.05, help="fraction of samples held out (for --eval)")
    p.add_argument("--eval", type=int, default=0, metavar="N", help="DDIM-20 track metric on N held-in + N held-out")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log-every", type=int, default=20)
    tp.add_arguments(p)
    args = p.parse_args()

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)  # the model's initialisation: the same on every rank
    np.random.seed(args.seed)
    if not (args.data or args.synthetic):
        p.error("--data or --synthetic is required")
    if not (0.0 <= args.color_augment < 1.0):
        p.error("--color-augment must be in [0, 1)")
    if args.targets == "displacement" and not (args.displacement_scale > 0 and math.isfinite(args.displacement_scale)):
        p.error("--displacement-scale must be > 0")
    try:
        point_features = ref.parse_point_features(args.point_features)
    except ValueError as e:
        p.error(f"--point-features: {e}")
    try:
        args.correlation_stages = ref.parse_point_features(args.correlation)
    except ValueError as e:
        p.error(f"--correlation: {str(e).replace('point_features', 'correlation')}")
    context_tokens = args.context_tokens.strip() or None
    if context_tokens is not None and context_tokens not in ref.ENCODER_STAGES:
        p.error(f"--context-tokens: '{context_tokens}' is not one of {', '.join(ref.ENCODER_STAGES)}")
    try:
        par = tp.Parallel(args.device, args.dist_backend)
    except ValueError as e:
        p.error(f"--device {args.device}: {e}")
    rc = run(args, par, point_features, context_tokens)
    par.close()
    return rc


def run(args, par, point_features, context_tokens):
    if args.synthetic:
        if par.main:  # one writer; the other ranks read it after the barrier
            ds.make_synthetic(args.synthetic, seed=args.seed)
        par.barrier()
        args.data = [args.synthetic]
    try:
        data = load_datasets(args.data)
    except ds.DatasetError as e:
        if par.main:
            print(f"train_tracks: {e}", file=sys.stderr)
        return 2
    N, P, H, _ = data["tracks"].shape
    train_idx, held_idx = split_indices(N, args.holdout, args.seed)
    par.log(f"dataset {' + '.join(args.data)}: {N} samples ({len(train_idx)} train, {len(held_idx)} held out), "
            f"P = {P}, H = {H}")

    model = ref.TrackDiT(horizon=H, hidden=args.hidden, depth=args.depth, num_heads=args.heads, num_points=P,
                         learn_sigma=True, pos_embed=False, with_vision_encoder=True, encoder_width=args.encoder_width,
                         encoder_pool_grid=args.encoder_grid, point_features=point_features,
                         context_tokens=context_tokens, correlation=args.correlation_stages)
    dit_initialize(model)
    if args.init:
        try:
            added = load_init(model, args.init)
        except ds.DatasetError as e:
            if par.main:
                print(f"train_tracks: --init: {e}", file=sys.stderr)
            return 2
        par.log(f"initialised from {args.init}" + (f" (new, zero: {', '.join(added)})" if added else ""))
    model.to(par.device)
    model.train()
    nparams = sum(q.numel() for q in model.parameters())
    n_pts = P if args.points <= 0 or args.points >= P else args.points
    ranks = f", {par.world} ranks (batch {args.batch} each)" if par.distributed else ""
    par.log(f"TrackDiT hidden {args.hidden}, depth {args.depth}, {args.heads} heads, H = {H}, encoder width "
            f"{args.encoder_width} (pool grid {args.encoder_grid}, point features {','.join(point_features) or 'none'}, "
            f"correlation {','.join(args.correlation_stages) or 'none'}, "
            f"context tokens {context_tokens or 'none'}): "
            f"{nparams / 1e6:.2f} M parameters; batch {args.batch}, {n_pts} points, lr {args.lr}, {args.threads} "
            f"threads, device {par.device}{ranks}, budget {args.minutes} min")
    enc = Encoding(args.coord_lo, args.coord_hi, args.targets, args.displacement_scale)
    ema, step, seen, losses, seconds = train(args, par, model, data, train_idx, enc, n_pts)
    if args.check_replicas and tp.check_replicas(par, "train_tracks", model, ema):
        return 1
    if not par.main:
        return 0

    # Export the EMA weights.
    model.load_state_dict(ema.shadow)
    tensors = {k: v.detach().float().cpu().contiguous() for k, v in model.state_dict().items()}
    meta = {"format": "track2act.dit", "architecture": "DiT-NoPosEmb", "hidden_size": args.hidden,
            "depth": args.depth, "num_heads": args.heads, "horizon": H, "learn_sigma": "true", "num_points": P,
            **enc.metadata(), "has_vision_encoder": "true",
            "encoder_width": args.encoder_width, "encoder_pool_grid": args.encoder_grid,
            **({"point_features": ",".join(point_features)} if point_features else {}),
            **({"context_tokens": context_tokens} if context_tokens else {}),
            **({"correlation": ",".join(args.correlation_stages)} if args.correlation_stages else {}), "trained": "true", "source": "tools/train_tracks.py",
            "objective": "iddpm-hybrid: eps MSE + VLB (learned-range variance), linear betas, 1000 steps",
            "variance": "learned_range", "ema_decay": args.ema, "train_steps": step, "train_samples": seen,
            "train_seconds": f"{seconds:.0f}", "train_batch": args.batch, "train_points": n_pts, "train_lr": args.lr,
            "train_seed": args.seed, "train_color_augment": args.color_augment, "train_init": os.path.basename(args.init) if args.init else "",
            **({"train_ranks": par.world} if par.distributed else {}),
            "dataset": "; ".join(ds.generator_command(d) for d in args.data), "dataset_samples": N}
    ref.write_safetensors(args.out, tensors, meta)
    print(f"wrote {args.out} (EMA weights, {step} steps, {seen} samples, {seconds / 60:.1f} min)", flush=True)

    tail = losses[-max(1, min(len(losses), 50)):]
    metrics = {"script": "tools/train_tracks.py", "out": os.path.abspath(args.out), "steps": step,
               "samples_seen": seen, "seconds": seconds, "samples_per_second": seen / max(seconds, 1e-9),
               "final_loss": float(np.mean(tail)) if tail else None, "dataset": [ds.generator_command(d) for d in args.data],
               "dataset_samples": int(N), "train_samples": int(len(train_idx)), "held_out_samples": int(len(held_idx)),
               "objective": meta["objective"], "learn_sigma": True, "ranks": par.world, "config": vars(args)}
    if args.eval > 0:
        metrics["eval"] = run_eval(args, model, data, train_idx, held_idx, enc, par.device)
    mpath = args.metrics or os.path.splitext(args.out)[0] + ".json"
    with open(mpath, "w") as f:
        json.dump(metrics, f, indent=1)
    print(f"wrote {mpath}", flush=True)
    return 0


def load_init(model, path):
    """--init: the weights of a file this script wrote -> the names of the extensions' tensors it lacked (zero)."""
    tensors, _ = ds.read_safetensors(path)
    state = {k: torch.from_numpy(v) for k, v in tensors.items()}
    own = model.state_dict()
    added = [k for k in own if k.startswith(("point_embedder.", "context_embedder.", "context_type",
                                             "correlation_embedder.")) and k not in state]
    # Extensions added to a model trained without them: zero projections start from the loaded model's function
    # (exactly for point features; image tokens are still attended to), and training learns how much to use them.
    for k in added:
        state[k] = torch.zeros_like(own[k])
    if "context_pos" in own and "context_pos" not in state:
        state["context_pos"] = own["context_pos"]  # the fixed sin-cos table
    if "correlation_scale" in own and "correlation_scale" not in state:
        state["correlation_scale"] = own["correlation_scale"]  # its initial value, not zero (a flat distribution)
        added.append("correlation_scale (10)")
    model.load_state_dict(state)
    return added


def train(args, par, model, data, train_idx, enc, n_pts):
    """The shared loop (t2a_training.train_loop) over the track samples -> (ema, steps, samples, losses, seconds)."""
    sch = Schedule(1000).to(par.device)
    seed = par.stream_seed(args.seed)  # each rank its own batches; rank 0 those of a single-process run
    gen = torch.Generator().manual_seed(seed + 1)
    rng = np.random.default_rng(seed + 2)
    loss_fn = par.wrap(TrackLoss(model, sch))
    P = data["tracks"].shape[1]

    def loss_step():
        b = rng.choice(train_idx, size=args.batch, replace=len(train_idx) < args.batch)
        tr = data["tracks"][b]
        if n_pts < P:
            sel = np.argsort(rng.random((args.batch, P)), axis=1)[:, :n_pts]
            tr = np.take_along_axis(tr, sel[:, :, None, None], axis=1)
        x0 = enc.encode(tr).to(par.device)
        t, noise = draw_noise(sch, x0.shape, gen)
        initial_u8, goal_u8 = color_augment(data["initial"][b], data["goal"][b], rng, args.color_augment)
        inputs = condition_inputs(initial_u8, goal_u8, tr, par.device)
        weight = moving_point_weights(tr, args.moving_weight)
        loss, mse, vb = loss_fn(*inputs, x0, t.to(par.device), noise.to(par.device),
                                None if weight is None else weight.to(par.device))
        return loss, f"mse {mse.item():.4f}, vb {vb.item():.4f}"

    return t2a_training.train_loop(args, par, model, loss_step)


def run_eval(args, model, data, train_idx, held_idx, enc, device):
    """--eval N: DDIM-20 on N held-in and N held-out samples (rank 0 only), printed and returned for the metrics."""
    t1 = time.time()
    erng = np.random.default_rng(args.seed + 3)
    held_in = np.sort(erng.choice(train_idx, size=min(args.eval, len(train_idx)), replace=False))
    held_out = held_idx[:args.eval]
    out = {"sampler": "ddim20 (eta 0), 400 points, EMA weights",
           "held_in": evaluate(model, data, held_in, enc, args.seed + 4, device),
           "held_out": evaluate(model, data, held_out, enc, args.seed + 5, device)}
    for k in ("held_in", "held_out"):
        r = out[k]
        if r:
            print(f"eval {k}: {r['samples']} samples, Delta {r['delta']:.4f} vs no-motion {r['delta_no_motion']:.4f}"
                  f" (moving points {r['delta_moving']:.4f} vs {r['delta_moving_no_motion']:.4f}); endpoint error "
                  f"{r['mean_endpoint_error_px']:.2f} px vs {r['mean_endpoint_error_no_motion_px']:.2f}",
                  flush=True)
    out["seconds"] = time.time() - t1
    return out


if __name__ == "__main__":
    sys.exit(main())
