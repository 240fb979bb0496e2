#!/usr/bin/python3
"""Writes the PyTorch reference files for the C++ residual-policy tests (tests/data/policy/).

Regenerate with Debian's python3-torch (deterministic: the same bytes every run):
  /usr/bin/python3 tools/make_policy_reference.py [--out tests/data/policy]

The network is tools/t2a_reference_policy.py (ResidualPolicyRef; its docstring lists every tensor name).

Files:
  policy_small.safetensors      weights of a small ResidualPolicyRef without the vision encoder: depth 2, hidden 64,
                                4 heads, H = 8, h = 4 (used with P = 25 tracks), every weight random and non-zero
                                (t2a_reference_model.fill_random, seeded), including final_layer.fc2 and all adaLN
                                layers; metadata as export_safetensors writes it (architecture, num_heads, horizon,
                                plan_horizon, mode = residual, coord_lo = 0, coord_hi = 96, ...).
  policy_small_ref.safetensors  one input and its outputs, float32:
                                  tracks (2H, P)   normalised tracks (channel 2*t + k, column = track), in -1..1
                                  plan (h, 10)     plan tokens: translation ~0.5 m, 6D of a real rotation, gripper
                                  step (1,)        control step index, float
                                  z_cur (512), z_goal (512)   image embeddings
                                  cond (D), tokens (P + h, D), block_0, block_1 (P + h, D), out (h, 7)
  policy_point_features_ref.safetensors
                                the point-feature extension (metadata point_features = layer2,layer3): the same sizes
                                with a ResNet18-GN of width 16, every weight from the deterministic generator
                                (t2a_reference_model.generated_tensor; names and shapes in the metadata 'weights', the
                                model's metadata in 'model_metadata'), so the file holds only inputs and results:
                                  current_image, goal_image (128, 128, 3) uint8 (those of
                                  make_point_feature_reference.py), tracks (2H, P) with two ends outside the image
                                  (the sampling clamps), plan, step, z_cur, z_goal (128), point_inputs (P, 2F),
                                  cond, tokens, block_0, block_1, out
"""

import argparse
import math
import os
import sys

import json

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import make_point_feature_reference as pfr  # noqa: E402
import t2a_reference_model as ref  # noqa: E402
import t2a_reference_policy as pol  # noqa: E402

SMALL = {"depth": 2, "hidden": 64, "num_heads": 4, "horizon": 8, "plan_horizon": 4}
NUM_POINTS = 25
STEP = 17.0


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]], dtype=torch.float64)


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return torch.tensor([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]], dtype=torch.float64)


def make_tracks(g, horizon, points, lo=0.0, hi=96.0):
    """A 5x5 grid of query points in the model image, each moving smoothly (a common drift plus a little jitter)."""
    grid = int(round(math.sqrt(points)))
    assert grid * grid == points
    ticks = torch.linspace(16.0, 80.0, grid, dtype=torch.float64)
    ys, xs = torch.meshgrid(ticks, ticks, indexing="ij")  # point j*g + i: rows of constant y, x fastest
    start = torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=1)  # (P, 2) pixels
    drift = torch.tensor([1.5, -0.8], dtype=torch.float64)
    steps = torch.arange(horizon, dtype=torch.float64)
    jitter = (torch.rand((points, horizon, 2), generator=g, dtype=torch.float64) - 0.5) * 0.6
    jitter[:, 0] = 0.0  # step 0 is the query point itself
    px = start[:, None, :] + steps[None, :, None] * drift + jitter.cumsum(dim=1)  # (P, H, 2)
    tracks = pol.tracks_to_model_layout(pol.normalize_coords(px, lo, hi))  # (2H, P)
    assert tracks.abs().max() < 1.0
    return tracks.float()


def make_plan(plan_horizon):
    """Gripper pointing down (R = Rz(yaw) Rx(pi)), approaching and closing over the window."""
    tokens = []
    for k in range(plan_horizon):
        translation = torch.tensor([0.48 + 0.01 * k, -0.05 + 0.004 * k, 0.32 - 0.03 * k], dtype=torch.float64)
        rotation = rot_z(0.35 + 0.05 * k) @ rot_x(math.pi)
        gripper = torch.tensor(max(0.0, 1.0 - 0.3 * k), dtype=torch.float64)
        tokens.append(pol.plan_token(translation, rotation, gripper))
    return torch.stack(tokens).float()


POINT_STAGES = ("layer2", "layer3")


def write_point_feature_reference(path):
    """The point-feature policy's reference (see the module docstring)."""
    model = pol.ResidualPolicyRef(with_encoder=True, encoder_width=16, point_features=POINT_STAGES, **SMALL)
    ref.fill_generated(model)
    model.eval()
    g = torch.Generator().manual_seed(20261217)
    tracks = make_tracks(g, SMALL["horizon"], NUM_POINTS)
    last = 2 * (SMALL["horizon"] - 1)
    tracks[last:, 0] = torch.tensor([-1.2, -1.1])  # ends left of and above the image: the sampling clamps
    tracks[last:, 1] = torch.tensor([1.9, 1.7])  # right of and below it (normalised over 0..96 px)
    plan = make_plan(SMALL["plan_horizon"])
    step = torch.tensor([STEP])
    current, goal = pfr.images()
    planar = [torch.from_numpy(im).permute(2, 0, 1).float().unsqueeze(0) for im in (current, goal)]
    with torch.no_grad():
        z_cur, m_cur = model.encode_with_maps(planar[0])
        z_goal, m_goal = model.encode_with_maps(planar[1])
        out, inter = model.forward_with_intermediates(tracks[None], plan[None], step, z_cur, z_goal, (m_cur, m_goal))
        assert torch.equal(out, model.predict(tracks[None], plan[None], step, planar[0], planar[1]))
    tensors = {"current_image": torch.from_numpy(current), "goal_image": torch.from_numpy(goal), "tracks": tracks,
               "plan": plan, "step": step, "z_cur": z_cur[0], "z_goal": z_goal[0],
               "point_inputs": inter["point_inputs"][0], "cond": inter["cond"][0], "tokens": inter["tokens"][0]}
    for i in range(len(model.blocks)):
        tensors[f"block_{i}"] = inter[f"block_{i}"][0]
    tensors["out"] = out[0]
    meta = {"weights": json.dumps([[n, list(p.shape)] for n, p in model.state_dict().items()], separators=(",", ":")),
            "model_metadata": json.dumps({k: str(v) for k, v in model.metadata().items()}, separators=(",", ":"))}
    ref.write_safetensors(path, tensors, meta)
    print(f"{path}: {os.path.getsize(path)} bytes; max |out| {out.abs().max():.3f}, "
          f"max |point input| {inter['point_inputs'].abs().max():.3f}")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=os.path.join(here, "..", "tests", "data", "policy"))
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    torch.set_num_threads(1)
    torch.manual_seed(0)  # the constructor's initialisation (overwritten below, but keep it reproducible)

    g = torch.Generator().manual_seed(20250301)
    model = pol.ResidualPolicyRef(with_encoder=False, **SMALL)
    ref.fill_random(model, g)
    model.eval()
    for name, p in model.named_parameters():
        assert bool((p != 0).all()), f"{name} has a zero entry"

    tracks = make_tracks(g, SMALL["horizon"], NUM_POINTS)
    plan = make_plan(SMALL["plan_horizon"])
    step = torch.tensor([STEP])
    z_cur = torch.rand((512,), generator=g) * 2
    z_goal = torch.rand((512,), generator=g) * 2

    with torch.no_grad():
        out, inter = model.forward_with_intermediates(tracks[None], plan[None], step, z_cur[None], z_goal[None])
        # Self-checks: a fresh (zero-initialised) policy returns exactly 0; batching does not change a sample.
        fresh = pol.ResidualPolicyRef(with_encoder=False, **SMALL).eval()
        assert bool((fresh(tracks[None], plan[None], step, z_cur[None], z_goal[None]) == 0).all())
        batch_out = model(torch.stack([tracks, -tracks]), torch.stack([plan, plan]), torch.tensor([STEP, 3.0]),
                          torch.stack([z_cur, z_goal]), torch.stack([z_goal, z_cur]))
        assert torch.allclose(batch_out[0], out[0], atol=1e-6)

    pol.export_safetensors(model, os.path.join(args.out, "policy_small.safetensors"))
    tensors = {"tracks": tracks, "plan": plan, "step": step, "z_cur": z_cur, "z_goal": z_goal,
               "cond": inter["cond"][0], "tokens": inter["tokens"][0]}
    for i in range(len(model.blocks)):
        tensors[f"block_{i}"] = inter[f"block_{i}"][0]
    tensors["out"] = out[0]
    meta = {"num_heads": SMALL["num_heads"], "num_points": NUM_POINTS, "horizon": SMALL["horizon"],
            "plan_horizon": SMALL["plan_horizon"]}
    ref.write_safetensors(os.path.join(args.out, "policy_small_ref.safetensors"), tensors, meta)
    write_point_feature_reference(os.path.join(args.out, "policy_point_features_ref.safetensors"))
    for name in sorted(os.listdir(args.out)):
        print(f"{name}: {os.path.getsize(os.path.join(args.out, name))} bytes")
    print("out =", out[0].tolist())


if __name__ == "__main__":
    main()
