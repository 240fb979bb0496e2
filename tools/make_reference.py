#!/usr/bin/python3
"""Writes the PyTorch reference files for the C++ network tests (tests/data/nn/).

Run with Debian's python3-torch:  /usr/bin/python3 tools/make_reference.py [--out tests/data/nn]

Files:
  dit_small.safetensors      weights of a small TrackDiT (depth 2, hidden 64, 4 heads, H = 8, 25 points),
                             random non-zero everywhere, with the converter's metadata.
  dit_small_ref.safetensors  inputs (x (C, P), t, z (1024)) for two samples and every intermediate: x_embed,
                             condition, block{i}, out (2C, P); the same for the pos_embed variant (prefix pos.).
  resnet_ref.safetensors     ResNet18-GN at full width with generated weights (t2a_reference_model.generated_tensor;
                             their names and shapes are in the metadata 'weights'), two uint8 images (2, 3, 128, 128),
                             both embeddings and the stem / layer1..4 outputs of image 1 (NCHW).
  resnet16_ref.safetensors   the same at base width 16 (embedding 128, as small demo models use): one image, its
                             embedding, stem and layer4 output.
  dit_wide_ref.safetensors   released width (hidden 1024, 16 heads, 400 points) with one block and generated weights:
                             condition path and block output, final output.
"""

import argparse
import json
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import t2a_reference_model as ref  # noqa: E402


def metadata_for(model, horizon, num_points):
    hidden = model.x_embedder.out_features
    return {
        "format": "track2act.dit",
        "architecture": "DiT-PosEmb" if model.pos_embed is not None else "DiT-NoPosEmb",
        "hidden_size": hidden,
        "depth": len(model.blocks),
        "num_heads": model.num_heads,
        "horizon": horizon,
        "learn_sigma": "true" if model.out_channels == 2 * model.in_channels else "false",
        "num_points": num_points,
        "coord_lo": "0",
        "coord_hi": "96",
    }


def weight_list(module):
    return json.dumps([[n, list(p.shape)] for n, p in module.state_dict().items()], separators=(",", ":"))


def dit_outputs(model, x, t, z, prefix):
    out, inter = model.forward_with_intermediates(x, t, z)
    tensors = {}
    for s in range(x.shape[0]):
        p = f"{prefix}s{s}."
        tensors[p + "x_embed"] = inter["x_embed"][s]
        tensors[p + "condition"] = inter["condition"][s]
        for i in range(len(model.blocks)):
            tensors[p + f"block{i}"] = inter[f"block{i}"][s]
        tensors[p + "out"] = out[s]
    return tensors


def make_small(out_dir):
    g = torch.Generator().manual_seed(20240917)
    horizon, points = 8, 25
    model = ref.TrackDiT(horizon=horizon, hidden=64, depth=2, num_heads=4, num_points=points, with_vision_encoder=False)
    ref.fill_random(model, g)
    model.eval()
    c = model.in_channels
    x = torch.rand((2, c, points), generator=g) * 2 - 1
    t = torch.tensor([17.0, 999.0])
    z = torch.rand((2, 1024), generator=g) * 4
    weights = model.state_dict()
    ref.write_safetensors(os.path.join(out_dir, "dit_small.safetensors"), weights, metadata_for(model, horizon, points))

    with torch.no_grad():
        tensors = {"x": x, "t": t, "z": z}
        tensors.update(dit_outputs(model, x, t, z, ""))
        pos_model = ref.TrackDiT(horizon=horizon, hidden=64, depth=2, num_heads=4, num_points=points,
                                 with_vision_encoder=False, pos_embed=True)
        pos_model.load_state_dict({**weights, "pos_embed": pos_model.pos_embed.detach().clone()})
        tensors["pos_embed"] = pos_model.pos_embed.detach()
        tensors.update(dit_outputs(pos_model, x, t, z, "pos."))
    ref.write_safetensors(os.path.join(out_dir, "dit_small_ref.safetensors"), tensors,
                          {"num_samples": 2, "num_heads": 4})


def make_resnet(out_dir):
    g = torch.Generator().manual_seed(7)
    net = ref.ResNet18GN()
    ref.fill_generated(net)
    net.eval()
    images = torch.randint(0, 256, (2, 3, 128, 128), generator=g, dtype=torch.uint8)
    with torch.no_grad():
        inter = net.forward_intermediates(images.float())
    tensors = {"images": images, "embedding": inter["embedding"]}
    for k in ["stem", "layer1", "layer2", "layer3", "layer4"]:
        tensors["image1." + k] = inter[k][1]
    ref.write_safetensors(os.path.join(out_dir, "resnet_ref.safetensors"), tensors,
                          {"weights": weight_list(net), "prefix": ""})


def make_resnet_narrow(out_dir):
    """A narrow encoder (base width 16, embedding 128), the size small demo models use."""
    g = torch.Generator().manual_seed(9)
    net = ref.ResNet18GN(width=16)
    ref.fill_generated(net)
    net.eval()
    images = torch.randint(0, 256, (1, 3, 128, 128), generator=g, dtype=torch.uint8)
    with torch.no_grad():
        inter = net.forward_intermediates(images.float())
    tensors = {"images": images, "embedding": inter["embedding"]}
    for k in ["stem", "layer4"]:
        tensors["image0." + k] = inter[k][0]
    ref.write_safetensors(os.path.join(out_dir, "resnet16_ref.safetensors"), tensors,
                          {"weights": weight_list(net), "prefix": "", "width": 16})


def make_wide(out_dir):
    g = torch.Generator().manual_seed(11)
    horizon, points = 8, 400
    model = ref.TrackDiT(horizon=horizon, hidden=1024, depth=1, num_heads=16, num_points=points,
                         with_vision_encoder=False)
    ref.fill_generated(model)
    model.eval()
    x = torch.rand((1, model.in_channels, points), generator=g) * 2 - 1
    t = torch.tensor([637.0])
    z = torch.rand((1, 1024), generator=g) * 4
    with torch.no_grad():
        out, inter = model.forward_with_intermediates(x, t, z)
    tensors = {"x": x[0], "t": t, "z": z[0], "condition": inter["condition"][0], "block0": inter["block0"][0],
               "out": out[0]}
    meta = metadata_for(model, horizon, points)
    meta["weights"] = weight_list(model)
    ref.write_safetensors(os.path.join(out_dir, "dit_wide_ref.safetensors"), tensors, meta)


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=os.path.join(here, "..", "tests", "data", "nn"))
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    torch.set_num_threads(1)
    make_small(args.out)
    make_resnet(args.out)
    make_resnet_narrow(args.out)
    make_wide(args.out)
    for name in sorted(os.listdir(args.out)):
        print(f"{name}: {os.path.getsize(os.path.join(args.out, name))} bytes")


if __name__ == "__main__":
    main()
