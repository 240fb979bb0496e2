#!/usr/bin/python3
"""PyTorch reference of the Track2Act residual policy network (docs/design.md §4), the contract that the C++
`policy::ResidualPolicy` follows. Also the spec for training scripts.

Run with Debian's python3-torch. `/usr/bin/python3 tools/t2a_reference_policy.py --bench` times the paper-size network
on this machine's CPU (see `bench` below); the parity files are written by tools/make_policy_reference.py.

The building blocks are those of tools/t2a_reference_model.py (imported, not copied): ResNet18GN, TimestepEmbedder,
DiTBlock (adaLN-Zero), modulate, write_safetensors.

Sizes: D hidden width, H track horizon (track steps), P number of tracks (free: nothing depends on it), h plan horizon
(plan tokens), 'heads' attention heads (D divisible by heads).

Tensor names (state_dict = safetensors names, all float32; Linear weights are (out, in) as in PyTorch):
  vision_encoder.*              optional; the ResNet18-GN of t2a_reference_model (same names, docs/design.md §3),
                                shared for the current image I_t and the goal G: (N, 3, 128, 128) float 0..255 -> 512
  track_embedder.weight (D, 2H), .bias (D)
                                one token per track; the tracks input is (2H, P) exactly like the track DiT's x:
                                channel 2*t + k = coordinate k (0 = x, 1 = y) of step t, normalised as docs/design.md
                                section 3 (2 * (u - lo) / (hi - lo) - 1, CoordinateNormalization (lo, hi)); the
                                token of track i is column i
  plan_embedder.weight (D, 10), .bias (D)
                                one token per plan step: [translation (3, m, robot base frame), 6D rotation = first two
                                columns of R, column-major R00 R10 R20 R01 R11 R21, gripper opening 0..1]
  plan_pos_embed (1, h, D)      learned, added to the h embedded plan tokens (their order); its shape defines h
  t_embedder.mlp.0.weight (D, 256), .bias; t_embedder.mlp.2.weight (D, D), .bias
                                the DiT TimestepEmbedder (float32 256-d [cos, sin] frequency embedding, Linear, SiLU,
                                Linear) of the control step index t (0..49, as a float)
  y_embedder.weight (D, 1024), .bias (D)
                                on concat(z_cur, z_goal), the two 512-d image embeddings
  blocks.{i}.attn.qkv (3D, D), attn.proj (D, D), mlp.fc1 (4D, D), mlp.fc2 (D, 4D), adaLN_modulation.1 (6D, D)
                                (each .weight and .bias): the DiT blocks of t2a_reference_model, unchanged (norm1 /
                                norm2 LayerNorm without affine, eps 1e-6; GELU tanh; adaLN chunks shift_msa, scale_msa,
                                gate_msa, shift_mlp, scale_mlp, gate_mlp on SiLU(c))
  final_layer.adaLN_modulation.1.weight (2D, D), .bias (2D)
                                on SiLU(c), chunked shift then scale
  final_layer.fc1.weight (D, D), .bias (D); final_layer.fc2.weight (7, D), .bias (7)
  point_embedder.weight (D, 2F), .bias (D)
                                only with point features (metadata point_features, this library's extension, as the
                                track model's, docs/design.md §10): the current and goal images' encoder maps at the
                                named stages (F channels together) sampled at each track's planned end (its last
                                step, in 128-px pixels u = lo + (x + 1) / 2 * (hi - lo)), concatenated [current
                                stages..., goal stages...], projected and added to that track's token, so the token
                                sees whether the object has arrived where the track ends. Zero-initialised.

Forward:
  c      = t_embedder(t) + y_embedder(concat(z_cur, z_goal))                                 (D)
  x      = concat(track_embedder(tracks^T) (P, D), plan_embedder(plan) + plan_pos_embed (h, D))  (P + h, D)
           (no other position embedding); with point features the track rows add point_embedder(features)
  x      = blocks[i](x, c) for every block
  y      = the LAST h rows of x
  shift, scale = final_layer.adaLN_modulation.1(SiLU(c)).chunk(2)
  y      = LayerNorm_noaffine_eps1e-6(y) * (1 + scale) + shift
  out    = final_layer.fc2(GELU_tanh(final_layer.fc1(y)))                                    (h, 7)
  out[k] = [delta translation (3, m, base frame), delta rotation vector (3, rad, base frame), delta gripper] for plan
           step t + k; in mode "actions" the same 7 numbers are the absolute action (translation, rotation vector,
           opening). Composition (residual.hpp): translation adds, R = exp(dw) * R_plan, gripper adds and clamps to 0..1.

A fresh model (constructor) is initialised DiT-style with zero adaLN layers and zero final fc2 (weight and bias), so
an untrained policy returns exactly 0 (the open-loop plan).

Metadata of an exported file (strings): architecture = "track2act-residual-policy", num_heads, horizon (H),
plan_horizon (h), mode ("residual" or "actions"), coord_lo, coord_hi (default 0 and 96); informational: format =
"track2act.policy", hidden_size, depth.
"""

import argparse
import os
import statistics
import subprocess
import sys
import time

import torch
import torch.nn as nn

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import t2a_reference_model as ref  # noqa: E402

ARCHITECTURE = "track2act-residual-policy"
PLAN_TOKEN_SIZE = 10
ACTION_SIZE = 7
MODES = ("residual", "actions")


class PolicyFinalLayer(nn.Module):
    """adaLN (shift, scale) on the plan tokens, then a two-layer MLP (D -> D, GELU tanh, D -> 7)."""

    def __init__(self, hidden, out_size=ACTION_SIZE):
        super().__init__()
        self.norm_final = nn.LayerNorm(hidden, elementwise_affine=False, eps=1e-6)
        self.adaLN_modulation = nn.Sequential(nn.SiLU(), nn.Linear(hidden, 2 * hidden, bias=True))
        self.fc1 = nn.Linear(hidden, hidden)
        self.act = nn.GELU(approximate="tanh")
        self.fc2 = nn.Linear(hidden, out_size)

    def forward(self, x, c):
        shift, scale = self.adaLN_modulation(c).chunk(2, dim=1)
        y = ref.modulate(self.norm_final(x), shift, scale)
        return self.fc2(self.act(self.fc1(y)))


class ResidualPolicyRef(nn.Module):
    """The residual policy. Default (paper) size: depth 12, hidden 512, 8 heads, H = 8, h = 4 (P = 400 tracks)."""

    def __init__(self, depth=12, hidden=512, num_heads=8, horizon=8, plan_horizon=4, mlp_ratio=4.0,
                 with_encoder=True, mode="residual", coord_lo=0.0, coord_hi=96.0, encoder_width=64, point_features=()):
        super().__init__()
        self.point_features = tuple(point_features)
        for s in self.point_features:
            if s not in ref.ENCODER_STAGES:
                raise ValueError(f"point_features names '{s}', expected some of {', '.join(ref.ENCODER_STAGES)}")
        if len(set(self.point_features)) != len(self.point_features):
            raise ValueError(f"point_features names a stage twice: {self.point_features}")
        if self.point_features and not with_encoder:
            raise ValueError("point_features need the vision encoder (with_encoder=True)")
        if hidden % num_heads != 0:
            raise ValueError(f"hidden {hidden} is not divisible by num_heads {num_heads}")
        if mode not in MODES:
            raise ValueError(f"mode '{mode}' is not one of {MODES}")
        self.horizon = horizon
        self.plan_horizon = plan_horizon
        self.num_heads = num_heads
        self.hidden = hidden
        self.mode = mode
        self.coord_lo = float(coord_lo)
        self.coord_hi = float(coord_hi)
        self.embedding_size = 8 * encoder_width  # one image embedding: 512 at the torchvision width
        if with_encoder:
            self.vision_encoder = ref.ResNet18GN(encoder_width)
        else:
            self.vision_encoder = None
        self.track_embedder = nn.Linear(2 * horizon, hidden)
        self.plan_embedder = nn.Linear(PLAN_TOKEN_SIZE, hidden)
        self.plan_pos_embed = nn.Parameter(torch.zeros(1, plan_horizon, hidden))
        self.t_embedder = ref.TimestepEmbedder(hidden)
        self.y_embedder = nn.Linear(2 * self.embedding_size, hidden)
        self.blocks = nn.ModuleList([ref.DiTBlock(hidden, num_heads, mlp_ratio) for _ in range(depth)])
        self.final_layer = PolicyFinalLayer(hidden)
        if self.point_features:
            f = sum(ref.stage_channels(s, encoder_width) for s in self.point_features)
            self.point_embedder = nn.Linear(2 * f, hidden)
        self.initialize_weights()

    # -- initialisation ---------------------------------------------------------------------------------------

    def initialize_weights(self):
        """DiT's initialisation for the transformer part (the encoder keeps PyTorch's defaults), then zero outputs."""

        def xavier(m):
            if isinstance(m, nn.Linear):
                nn.init.xavier_uniform_(m.weight)
                if m.bias is not None:
                    nn.init.zeros_(m.bias)

        for name, child in self.named_children():
            if name != "vision_encoder" and child is not None:
                child.apply(xavier)
        nn.init.normal_(self.plan_pos_embed, std=0.02)
        nn.init.normal_(self.t_embedder.mlp[0].weight, std=0.02)
        nn.init.normal_(self.t_embedder.mlp[2].weight, std=0.02)
        nn.init.normal_(self.y_embedder.weight, std=0.02)
        self.zero_init_outputs()

    def zero_init_outputs(self):
        """Zeroes every adaLN layer and the final fc2 (weight and bias): the policy then returns exactly 0."""
        with torch.no_grad():
            for block in self.blocks:
                block.adaLN_modulation[1].weight.zero_()
                block.adaLN_modulation[1].bias.zero_()
            self.final_layer.adaLN_modulation[1].weight.zero_()
            self.final_layer.adaLN_modulation[1].bias.zero_()
            self.final_layer.fc2.weight.zero_()
            self.final_layer.fc2.bias.zero_()
            if self.point_features:  # a policy extended from one without them starts as that policy
                self.point_embedder.weight.zero_()
                self.point_embedder.bias.zero_()

    # -- forward ----------------------------------------------------------------------------------------------

    def encode(self, images):
        """(N, 3, 128, 128) float 0..255 -> (N, 512) with the shared encoder (use it for I_t and for G)."""
        if self.vision_encoder is None:
            raise RuntimeError("this policy was built without a vision encoder (with_encoder=False)")
        return self.vision_encoder(images)

    def encode_with_maps(self, images):
        """-> (z as encode, {stage: (N, C, h, w)} of the point-feature stages)."""
        if self.vision_encoder is None:
            raise RuntimeError("this policy was built without a vision encoder (with_encoder=False)")
        out = self.vision_encoder.forward_intermediates(images)
        return out["embedding"], {s: out[s] for s in self.point_features}

    def track_ends_px(self, tracks):
        """tracks (B, 2H, P) normalised -> (B, P, 2) the last step of every track in 128-px pixels."""
        last = tracks[:, 2 * (self.horizon - 1):, :].transpose(1, 2)
        return (last + 1.0) * 0.5 * (self.coord_hi - self.coord_lo) + self.coord_lo

    def point_inputs(self, maps, tracks):
        """(B, P, 2F): the current then the goal image's stage maps sampled at every track's planned end."""
        q = self.track_ends_px(tracks)
        return torch.cat([ref.sample_point_features(m[s], q) for m in maps for s in self.point_features], dim=2)

    def predict(self, tracks, plan, step, cur_images, goal_images):
        """The whole policy from images (B, 3, 128, 128) 0..255: encoder, point features where the model has them."""
        if not self.point_features:
            return self(tracks, plan, step, self.encode(cur_images), self.encode(goal_images))
        z_cur, m_cur = self.encode_with_maps(cur_images)
        z_goal, m_goal = self.encode_with_maps(goal_images)
        return self(tracks, plan, step, z_cur, z_goal, maps=(m_cur, m_goal))

    def condition(self, step, z_cur, z_goal):
        return self.t_embedder(step) + self.y_embedder(torch.cat([z_cur, z_goal], dim=1))

    def forward_with_intermediates(self, tracks, plan, step, z_cur, z_goal, maps=None):
        """tracks (B, 2H, P), plan (B, h, 10), step (B,) float, z_cur / z_goal (B, 512) -> (out (B, h, 7), dict).
        maps: (current, goal) {stage: map} of encode_with_maps, needed with point features.

        The dict holds cond (B, D), tokens (B, P + h, D) after embedding, block_{i} (B, P + h, D), out (B, h, 7), and
        with point features point_inputs (B, P, 2F).
        """
        h = self.plan_horizon
        if tracks.dim() != 3 or tracks.shape[1] != 2 * self.horizon:
            raise ValueError(f"tracks must be (B, {2 * self.horizon}, P), got {tuple(tracks.shape)}")
        if plan.dim() != 3 or plan.shape[1:] != (h, PLAN_TOKEN_SIZE):
            raise ValueError(f"plan must be (B, {h}, {PLAN_TOKEN_SIZE}), got {tuple(plan.shape)}")
        inter = {}
        c = self.condition(step, z_cur, z_goal)
        inter["cond"] = c
        track_tokens = self.track_embedder(tracks.transpose(1, 2))
        if self.point_features:
            if maps is None:
                raise ValueError("this policy has point features: pass maps=(current, goal) from encode_with_maps")
            feats = self.point_inputs(maps, tracks)
            inter["point_inputs"] = feats
            track_tokens = track_tokens + self.point_embedder(feats)
        plan_tokens = self.plan_embedder(plan) + self.plan_pos_embed
        x = torch.cat([track_tokens, plan_tokens], dim=1)
        inter["tokens"] = x
        for i, block in enumerate(self.blocks):
            x = block(x, c)
            inter[f"block_{i}"] = x
        out = self.final_layer(x[:, -h:], c)
        inter["out"] = out
        return out, inter

    def forward(self, tracks, plan, step, z_cur, z_goal, maps=None):
        return self.forward_with_intermediates(tracks, plan, step, z_cur, z_goal, maps)[0]

    def metadata(self):
        extension = {"point_features": ",".join(self.point_features)} if self.point_features else {}
        return {**extension,
            "format": "track2act.policy",
            "architecture": ARCHITECTURE,
            "hidden_size": self.hidden,
            "depth": len(self.blocks),
            "num_heads": self.num_heads,
            "horizon": self.horizon,
            "plan_horizon": self.plan_horizon,
            "mode": self.mode,
            "coord_lo": format_number(self.coord_lo),
            "coord_hi": format_number(self.coord_hi),
        }


def format_number(v):
    return str(int(v)) if float(v).is_integer() else repr(float(v))


def export_safetensors(model, path, metadata=None):
    """Writes the state_dict as float32 under its own names, with the model's metadata (entries of `metadata`
    are added or override)."""
    meta = model.metadata()
    if metadata:
        meta.update(metadata)
    if meta["mode"] not in MODES:
        raise ValueError(f"metadata mode '{meta['mode']}' is not one of {MODES}")
    tensors = {name: t.detach().float() for name, t in model.state_dict().items()}
    ref.write_safetensors(path, tensors, meta)


# ---------------------------------------------------------------------------------------------------------------
# Input helpers (the same encodings as residual.hpp / docs/design.md §3), for training scripts.


def normalize_coords(u, lo=0.0, hi=96.0):
    return 2.0 * (u - lo) / (hi - lo) - 1.0


def tracks_to_model_layout(tracks):
    """(..., P, H, 2) pixel-space or normalised tracks -> (..., 2H, P): channel 2*t + k = coordinate k of step t."""
    *lead, p, hor, two = tracks.shape
    assert two == 2
    return tracks.reshape(*lead, p, 2 * hor).transpose(-1, -2)


def plan_token(translation, rotation, gripper):
    """translation (..., 3), rotation matrix (..., 3, 3), gripper (...) -> (..., 10)."""
    r6 = torch.cat([rotation[..., :, 0], rotation[..., :, 1]], dim=-1)
    return torch.cat([translation, r6, gripper.unsqueeze(-1)], dim=-1)


# ---------------------------------------------------------------------------------------------------------------
# CPU timing of the paper-size network (a reference figure for the C++ implementation).
#
# --bench starts one child process per thread count with a clean environment for the measurement: OPENBLAS_CORETYPE
# and OPENBLAS_L2_SIZE removed, OMP_NUM_THREADS set, and glibc malloc told never to return memory to the system
# (MALLOC_MMAP_THRESHOLD_ / MALLOC_TRIM_THRESHOLD_ / MALLOC_TOP_PAD_) so that page faults are not timed. The child
# times, under torch.inference_mode, (a) the transformer: condition + embeddings + 12 blocks + final layer for one
# sample (P = 400, h = 4), and (b) the ResNet18-GN encoder on one 128x128 image; warm-up, then the median of
# --repeats runs. --env KEY=VALUE (repeatable) adds variables to the child's environment for variants.
#
# Measured here (2-core AMD EPYC VM, Debian torch 1.13 with OpenBLAS-pthread + libgomp): 1 thread 262 ms for the
# transformer (about 34.5 GFLOP, i.e. ~130 GFLOP/s) and 13.9 ms for the encoder. At 2 threads the transformer was
# SLOWER (median ~460 ms, very noisy): OpenBLAS's own pthread pool (sized by OMP_NUM_THREADS) and libgomp's pool
# both spin on the same 2 cores; a lone 404x512x2048 matmul does scale (1.6x). With --env OPENBLAS_NUM_THREADS=1 at
# 2 threads: 253 ms and 11.5 ms.

BENCH_ENV = {"MALLOC_MMAP_THRESHOLD_": "10000000000", "MALLOC_TRIM_THRESHOLD_": "10000000000",
             "MALLOC_TOP_PAD_": "1000000000"}


def _median_ms(fn, warmup, repeats):
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) * 1e3)
    return statistics.median(times), min(times), max(times)


def bench_child(threads, repeats, points):
    torch.set_num_threads(threads)
    torch.manual_seed(0)
    model = ResidualPolicyRef(with_encoder=True)
    g = torch.Generator().manual_seed(1)
    ref.fill_random(model, g)  # non-zero everywhere, so nothing short-circuits
    model.eval()
    tracks = torch.rand((1, 2 * model.horizon, points), generator=g) * 2 - 1
    plan = torch.rand((1, model.plan_horizon, PLAN_TOKEN_SIZE), generator=g)
    step = torch.tensor([17.0])
    z_cur = torch.rand((1, 512), generator=g)
    z_goal = torch.rand((1, 512), generator=g)
    image = torch.rand((1, 3, 128, 128), generator=g) * 255
    with torch.inference_mode():
        net = _median_ms(lambda: model(tracks, plan, step, z_cur, z_goal), 3, repeats)
        enc = _median_ms(lambda: model.encode(image), 3, repeats)
    print(f"threads {threads} (torch.get_num_threads() = {torch.get_num_threads()}): "
          f"policy transformer (P = {points}, h = 4, 12 blocks, D = 512) median {net[0]:.2f} ms "
          f"[min {net[1]:.2f}, max {net[2]:.2f}]; ResNet18-GN encoder, one 128x128 image, median {enc[0]:.2f} ms "
          f"[min {enc[1]:.2f}, max {enc[2]:.2f}]; {repeats} runs", flush=True)


def bench(thread_counts, repeats, points, extra_env=()):
    print(f"torch {torch.__version__}, {os.cpu_count()} CPUs", flush=True)
    for n in thread_counts:
        env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")}
        env.update(BENCH_ENV)
        env["OMP_NUM_THREADS"] = str(n)
        for item in extra_env:
            key, _, value = item.partition("=")
            env[key] = value
        if extra_env:
            print("extra environment: " + " ".join(extra_env), flush=True)
        subprocess.run([sys.executable, os.path.abspath(__file__), "--bench-child", str(n), "--repeats", str(repeats),
                        "--points", str(points)], env=env, check=True)


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bench", action="store_true", help="time the paper-size network at 1 and 2 threads")
    parser.add_argument("--threads", default="1,2", help="thread counts for --bench (comma separated)")
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per measurement (median reported)")
    parser.add_argument("--points", type=int, default=400, help="number of tracks P for --bench")
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                        help="extra environment variable for the --bench child (repeatable)")
    parser.add_argument("--bench-child", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.bench_child:
        bench_child(args.bench_child, args.repeats, args.points)
    elif args.bench:
        bench([int(s) for s in args.threads.split(",")], args.repeats, args.points, args.env)
    else:
        parser.print_help()


if __name__ == "__main__":
    main()
