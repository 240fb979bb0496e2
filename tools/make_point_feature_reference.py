#!/usr/bin/python3
"""Writes the PyTorch references of the small models' extensions: point features
(tests/data/nn/point_features_ref.safetensors), point features with image tokens in context
(tests/data/nn/context_tokens_ref.safetensors) and point features with correlation
(tests/data/nn/correlation_ref.safetensors).

Run with Debian's python3-torch:  /usr/bin/python3 tools/make_point_feature_reference.py [--out tests/data/nn]

The model is a small TrackDiT with point features (t2a_reference_model: hidden 32, depth 2, 4 heads, H = 8,
ResNet18-GN of width 16 pooled to a 2 x 2 grid, point_features layer2,layer3,layer4; the second file adds
context_tokens layer3: 2 x 64 image tokens, the third correlation layer2,layer3: 256 + 64 cells), every weight from the
deterministic generator (t2a_reference_model.generated_tensor; names and shapes in the metadata 'weights', the
model's own metadata in 'model_metadata'), so the file holds only inputs and results:
  initial_image, goal_image  (128, 128, 3) uint8, the model image size (no resize)
  query                      (P, 2) query points in pixels, corners and borders included (the sampling clamps)
  z                          (2E) the two encoder embeddings, y (D) = y_embedder(z)
  point_inputs               (P, 2F) the stages' maps of start then goal sampled at the queries
  point_offsets              (P, D) point_embedder(point_inputs) (+ correlation_embedder(correlation_inputs)), added
                             to the tokens
  correlation_inputs         (P, 320) the correlation distributions (third file only)
  weight.NAME                a weight given explicitly instead of generated (correlation_scale: the generator's
                             values in [-1, 1) would make the distributions nearly flat)
  context                    (K, D) the image tokens (second file only)
  x (C, P), t                one DiT input, and its x_embed (P, D, offsets included), block{i} (P + K, D),
                             out (2C, P)
  ddim.initial (C, P), ddim.tracks (P, H, 2)   DDIM-5 (eta 0, x0 clipped) from that initial noise, displacement steps of
                             scale 16, tracks in pixels
"""

import argparse
import json
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import t2a_reference_diffusion as diff  # noqa: E402
import t2a_reference_model as ref  # noqa: E402

STAGES = ("layer2", "layer3", "layer4")
DISPLACEMENT_SCALE = 16.0
LO, HI = 0.0, 96.0


CORRELATION = ("layer2", "layer3")
CORRELATION_SCALE = (6.0, 9.0)


def model_metadata(context, correlation=()):
    extra = {"context_tokens": context} if context else {}
    if correlation:
        extra["correlation"] = ",".join(correlation)
    return {**extra, "format": "track2act.dit", "architecture": "DiT-NoPosEmb", "hidden_size": "32", "depth": "2",
            "num_heads": "4", "horizon": "8", "learn_sigma": "true", "num_points": "25", "coord_lo": "0",
            "coord_hi": "96", "has_vision_encoder": "true", "encoder_width": "16", "encoder_pool_grid": "2",
            "track_steps": "displacement", "displacement_scale": "16.0", "point_features": ",".join(STAGES)}


def images():
    rng = np.random.RandomState(11)
    yy, xx = np.mgrid[0:128, 0:128]
    out = []
    for k in range(2):
        base = np.stack([xx * 2, yy * 2, np.full_like(xx, 80)], axis=-1).astype(np.int64)
        cx, cy = 40 + 30 * k, 60 - 10 * k  # a bright square that moves between the images
        base[cy - 12:cy + 12, cx - 12:cx + 12] = [250, 230, 40]
        out.append(np.clip(base + rng.randint(-15, 16, base.shape), 0, 255).astype(np.uint8))
    return out


def write_reference(path, context, correlation=()):
    model = ref.TrackDiT(horizon=8, hidden=32, depth=2, num_heads=4, num_points=25, with_vision_encoder=True,
                         encoder_width=16, encoder_pool_grid=2, point_features=STAGES, context_tokens=context,
                         correlation=correlation)
    ref.fill_generated(model)
    explicit = {}
    if correlation:
        with torch.no_grad():
            model.correlation_scale.copy_(torch.tensor(CORRELATION_SCALE))
        explicit["correlation_scale"] = model.correlation_scale.detach().clone()
    model.eval()
    img0, img1 = images()
    planar = [torch.from_numpy(im).permute(2, 0, 1).float().unsqueeze(0) for im in (img0, img1)]
    xs = [0.0, 17.3, 64.0, 100.6, 128.0]
    ys = [0.0, 31.9, 70.2, 127.5, 128.0]
    query = torch.tensor([[x, y] for y in ys for x in xs], dtype=torch.float32)  # (P, 2)
    P, C = query.shape[0], 16
    g = torch.Generator().manual_seed(1618)
    x = torch.randn((1, C, P), generator=g)
    x[0, 0] = 2 * (query[:, 0] - LO) / (HI - LO) - 1
    x[0, 1] = 2 * (query[:, 1] - LO) / (HI - LO) - 1
    t = torch.tensor([437.0])
    with torch.no_grad():
        z, maps = model.encode_with_maps(planar[0], planar[1])
        inputs = model.point_inputs(maps, query.unsqueeze(0))
        extras = model.extras(maps, query.unsqueeze(0))
        offsets = extras["points"]
        y = model.y_embedder(z)
        out, inter = model.forward_with_intermediates(x, t, z, **extras)

        steps = 5
        d = diff.Diffusion.respaced(diff.linear_betas(1000), f"ddim{steps}")
        initial = torch.randn((1, C, P), generator=g)
        x_final = diff.ddim_sample(lambda xx, tt: model(xx, tt, z, **extras), d, x[:, :2], initial,
                                   torch.zeros((steps, 1, C, P)), eta=0.0, clip=True)[0]
    tracks = torch.zeros((P, 8, 2))
    tracks[:, 0] = query
    for s in range(1, 8):
        tracks[:, s, 0] = query[:, 0] + DISPLACEMENT_SCALE * x_final[2 * s]
        tracks[:, s, 1] = query[:, 1] + DISPLACEMENT_SCALE * x_final[2 * s + 1]

    tensors = {"initial_image": torch.from_numpy(img0), "goal_image": torch.from_numpy(img1), "query": query,
               "z": z[0], "y": y[0], "point_inputs": inputs[0], "point_offsets": offsets[0], "x": x[0], "t": t,
               "x_embed": inter["x_embed"][0], "out": out[0], "ddim.initial": initial[0], "ddim.tracks": tracks}
    for i in range(len(model.blocks)):
        tensors[f"block{i}"] = inter[f"block{i}"][0]
    if context:
        tensors["context"] = extras["context"][0]
    if correlation:
        with torch.no_grad():
            tensors["correlation_inputs"] = model.correlation_inputs(maps, query.unsqueeze(0))[0]
    for k, v in explicit.items():
        tensors["weight." + k] = v
    meta = {"weights": json.dumps([[n, list(p.shape)] for n, p in model.state_dict().items()], separators=(",", ":")),
            "model_metadata": json.dumps(model_metadata(context, correlation), separators=(",", ":")),
            "ddim_steps": str(steps)}
    ref.write_safetensors(path, tensors, meta)
    print(f"{path}: {os.path.getsize(path)} bytes; max |out| {out.abs().max():.3f}, "
          f"max |offset| {offsets.abs().max():.3f}, track range {tracks.min():.1f}..{tracks.max():.1f} px")


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=os.path.join(here, "..", "tests", "data", "nn"))
    args = parser.parse_args()
    torch.set_num_threads(1)
    write_reference(os.path.join(args.out, "point_features_ref.safetensors"), None)
    write_reference(os.path.join(args.out, "context_tokens_ref.safetensors"), "layer3")
    write_reference(os.path.join(args.out, "correlation_ref.safetensors"), None, CORRELATION)


if __name__ == "__main__":
    main()
