#!/usr/bin/python3
"""Writes the reference files for the C++ diffusion tests (tests/data/diffusion/).

Run with Debian's python3-torch:  /usr/bin/python3 tools/make_sampler_reference.py [--out tests/data/diffusion]

Files:
  schedule_ref.safetensors  float64 schedule quantities of 1000 linear steps (betas, alphas_cumprod, ...), the
                            cosine betas, and the respaced timestep sets (int64, ascending) for "250", "25",
                            "ddim50", "10,20,30" with their respaced betas.
  sampler_ref.safetensors   whole point-conditioned runs of the small DiT (tests/data/nn/dit_small.safetensors)
                            with every noise tensor: for each run R in ddpm10, ddpm50, ddim10 (eta 0.5),
                            dpmpp10, ddpm50clip / dpmpp10clip (x0 clipped) and dpmpp10second (second order
                            to the end, lower_order_final off): R.initial (C, P), R.noise (N, C, P) in sampling
                            order, R.final (C, P)
                            normalised (float32 run) and R.final64 (the same run in float64). Shared: z (1024),
                            points (P, 2) in 128x128 model-image pixels.
  resize_ref.safetensors    random RGB images (H, W, 3) uint8 of 200x150, 50x40 and 300x96 and their
                            PIL Image.resize((128, 128)) (default filter, BICUBIC) results.
  pipeline_ref.safetensors  images in, tracks out: two 96x72 RGB images (H, W, 3), query points (P, 2) in their
                            pixels, the encoder's z, 10 ancestral steps (x0 clipped) with recorded noise, and the
                            tracks (P, H, 2) in input pixels; the encoder has generate_tensor weights.
"""

import argparse
import json
import os
import struct
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import t2a_reference_model as ref  # noqa: E402
import t2a_reference_diffusion as diff  # noqa: E402


def read_safetensors(path):
    with open(path, "rb") as f:
        data = f.read()
    n = struct.unpack("<Q", data[:8])[0]
    header = json.loads(data[8:8 + n])
    out = {}
    types = {"F32": np.float32, "F64": np.float64, "I64": np.int64, "U8": np.uint8}
    for name, e in header.items():
        if name == "__metadata__":
            continue
        b, en = e["data_offsets"]
        arr = np.frombuffer(data[8 + n + b:8 + n + en], dtype=types[e["dtype"]]).reshape(e["shape"])
        out[name] = torch.from_numpy(arr.copy())
    return out


def make_schedule(out_dir):
    t = {}
    d = diff.Diffusion(diff.linear_betas(1000))
    for k in ["betas", "alphas_cumprod", "alphas_cumprod_prev", "sqrt_recip_alphas_cumprod",
              "sqrt_recipm1_alphas_cumprod", "posterior_variance", "posterior_log_variance_clipped",
              "posterior_mean_coef1", "posterior_mean_coef2"]:
        t["linear1000." + k] = torch.from_numpy(getattr(d, k).copy())
    t["cosine1000.betas"] = torch.from_numpy(diff.cosine_betas(1000))
    t["linear100.betas"] = torch.from_numpy(diff.linear_betas(100))
    for name, spacing in [("s250", "250"), ("s25", "25"), ("ddim50", "ddim50"), ("s10_20_30", "10,20,30")]:
        r = diff.Diffusion.respaced(diff.linear_betas(1000), spacing)
        t["timesteps." + name] = torch.tensor(sorted(diff.space_timesteps(1000, spacing)), dtype=torch.int64)
        t["respaced_betas." + name] = torch.from_numpy(r.betas.copy())
        t["respaced_posterior_log_variance_clipped." + name] = torch.from_numpy(r.posterior_log_variance_clipped.copy())
    ref.write_safetensors(os.path.join(out_dir, "schedule_ref.safetensors"), t)


def make_samplers(out_dir, nn_dir):
    weights = read_safetensors(os.path.join(nn_dir, "dit_small.safetensors"))
    horizon, points = 8, 25
    model = ref.TrackDiT(horizon=horizon, hidden=64, depth=2, num_heads=4, num_points=points,
                         with_vision_encoder=False)
    model.load_state_dict(weights)
    model.eval()
    m64 = ref.TrackDiT(horizon=horizon, hidden=64, depth=2, num_heads=4, num_points=points,
                       with_vision_encoder=False).double()
    m64.load_state_dict({k: v.double() for k, v in weights.items()})
    m64.eval()

    g = torch.Generator().manual_seed(31415)
    C = 2 * horizon
    z = torch.rand((1, 1024), generator=g) * 4
    # A 5x5 grid in the 128x128 model image (margin 8 px), as pixel coordinates.
    xs = torch.linspace(8, 120, 5)
    pix = torch.stack([xs.repeat(5), xs.repeat_interleave(5)], dim=1)  # (P, 2), x fastest
    norm = diff_norm(pix)

    def fn32(x, t):
        return model(x.float(), t, z)

    def fn64(x, t):
        freq = ref.timestep_frequency_embedding(t).double()  # float32 embedding, as the reference
        c = m64.t_embedder.mlp(freq) + m64.y_embedder(z.double())
        h = m64.x_embedder(x.transpose(1, 2))
        for blk in m64.blocks:
            h = blk(h, c)
        return m64.final_layer(h, c).transpose(1, 2)

    pts = norm.t().unsqueeze(0)  # (1, 2, P)
    tensors = {"z": z[0], "points": pix}
    report = {}
    # The random small model predicts eps far from the true noise, so without clipping x0 the tracks leave the
    # image by hundreds of normalised units; the *clip runs (x0 clipped to [-1, 1]) stay in range and give a
    # pixel difference of a realistic scale.
    for name, kind, steps in [("ddpm10", "ddpm", 10), ("ddpm50", "ddpm", 50), ("ddim10", "ddim", 10),
                              ("dpmpp10", "dpmpp", 10), ("ddpm50clip", "ddpmclip", 50),
                              ("dpmpp10clip", "dpmppclip", 10), ("dpmpp10second", "dpmpp2", 10)]:
        d = diff.Diffusion.respaced(diff.linear_betas(1000), str(steps))
        initial = torch.randn((1, C, points), generator=g)
        noise = torch.randn((steps, 1, C, points), generator=g)
        finals = []
        for fn, dt in [(fn32, torch.float32), (fn64, torch.float64)]:
            with torch.no_grad():
                if kind in ("ddpm", "ddpmclip"):
                    x = diff.ancestral_sample(fn, d, pts.to(dt), initial.to(dt), noise.to(dt),
                                              clip=kind == "ddpmclip")
                elif kind == "ddim":
                    x = diff.ddim_sample(fn, d, pts.to(dt), initial.to(dt), noise.to(dt), eta=0.5)
                else:
                    x = diff.dpmpp2m_sample(fn, d, pts.to(dt), initial.to(dt), clip=kind == "dpmppclip",
                                            lower_order_final=kind != "dpmpp2")
            finals.append(x[0])
        tensors[name + ".initial"] = initial[0]
        tensors[name + ".noise"] = noise[:, 0]
        tensors[name + ".final"] = finals[0].float()
        tensors[name + ".final64"] = finals[1].double()
        px = (finals[0].double() - finals[1]).abs().max().item() * 48.0  # normalised -> px: (hi - lo) / 2
        report[name] = px
        print(f"{name}: float32 vs float64 max difference {px:.4f} px (model image), max |x| {finals[0].abs().max():.2f}")
    ref.write_safetensors(os.path.join(out_dir, "sampler_ref.safetensors"), tensors,
                          {"f32_vs_f64_px": json.dumps(report), "model": "nn/dit_small.safetensors"})


def make_resize(out_dir):
    from PIL import Image  # Debian's python3-pil
    rng = np.random.RandomState(5)
    tensors = {}
    for name, (w, h) in [("down", (200, 150)), ("up", (50, 40)), ("wide", (300, 96))]:
        img = rng.randint(0, 256, (h, w, 3)).astype(np.uint8)
        out = np.asarray(Image.fromarray(img, "RGB").resize((128, 128)))
        tensors[name + ".input"] = torch.from_numpy(img.copy())
        tensors[name + ".output"] = torch.from_numpy(out.copy())
    import PIL
    ref.write_safetensors(os.path.join(out_dir, "resize_ref.safetensors"), tensors, {"pillow": PIL.__version__})


def make_pipeline(out_dir, nn_dir):
    """Images in, tracks out: PIL resize, the encoder (generated weights, as tests/predict builds them), the small
    DiT, 10 ancestral steps with x0 clipped, recorded noise; tracks in input pixels."""
    from PIL import Image
    weights = read_safetensors(os.path.join(nn_dir, "dit_small.safetensors"))
    model = ref.TrackDiT(horizon=8, hidden=64, depth=2, num_heads=4, num_points=25, with_vision_encoder=True)
    enc = {"vision_encoder." + k: ref.generated_tensor("" + k, v.shape)
           for k, v in ref.ResNet18GN().state_dict().items()}
    model.load_state_dict({**weights, **enc})
    model.eval()
    rng = np.random.RandomState(8)
    w, h = 96, 72
    yy, xx = np.mgrid[0:h, 0:w]
    imgs = []
    for k in range(2):
        base = np.stack([(xx * 255 // w), (yy * 255 // h), np.full_like(xx, 60 + 100 * k)], axis=-1)
        imgs.append(np.clip(base + rng.randint(-20, 21, base.shape), 0, 255).astype(np.uint8))
    small = [torch.from_numpy(np.array(Image.fromarray(im, "RGB").resize((128, 128)))).permute(2, 0, 1)
             .float().unsqueeze(0) for im in imgs]
    query = torch.tensor([[float(5 + 20 * i), float(4 + 15 * j)] for j in range(5) for i in range(5)])  # (P, 2)
    sx, sy = 128.0 / w, 128.0 / h
    pts = torch.stack([diff_norm(query[:, 0] * sx), diff_norm(query[:, 1] * sy)], dim=0).unsqueeze(0)
    g = torch.Generator().manual_seed(2718)
    steps = 10
    initial = torch.randn((1, 16, 25), generator=g)
    noise = torch.randn((steps, 1, 16, 25), generator=g)
    d = diff.Diffusion.respaced(diff.linear_betas(1000), str(steps))
    with torch.no_grad():
        z = model.encode(small[0], small[1])
        x = diff.ancestral_sample(lambda xi, t: model(xi, t, z), d, pts, initial, noise, clip=True)[0]
    tracks = torch.zeros((25, 8, 2))
    for t in range(8):
        tracks[:, t, 0] = ((x[2 * t] + 1) * 0.5 * 96.0) / sx
        tracks[:, t, 1] = ((x[2 * t + 1] + 1) * 0.5 * 96.0) / sy
    ref.write_safetensors(os.path.join(out_dir, "pipeline_ref.safetensors"),
                          {"initial_image": torch.from_numpy(imgs[0]), "goal_image": torch.from_numpy(imgs[1]),
                           "query": query, "initial": initial[0], "noise": noise[:, 0], "z": z[0], "tracks": tracks})


def diff_norm(pix, lo=0.0, hi=96.0):
    return 2 * (pix - lo) / (hi - lo) - 1


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=os.path.join(here, "..", "tests", "data", "diffusion"))
    parser.add_argument("--nn", default=os.path.join(here, "..", "tests", "data", "nn"))
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    torch.set_num_threads(1)
    make_schedule(args.out)
    make_samplers(args.out, args.nn)
    make_resize(args.out)
    make_pipeline(args.out, args.nn)
    for name in sorted(os.listdir(args.out)):
        print(f"{name}: {os.path.getsize(os.path.join(args.out, name))} bytes")


if __name__ == "__main__":
    main()
