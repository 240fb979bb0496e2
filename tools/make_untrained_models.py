#!/usr/bin/python3
"""Writes small UNTRAINED models (tests/data/models/) so that t2a-run and t2a-eval run end to end before trained
weights exist: the same file layout and code paths as real weights, but predictions are meaningless.

  track_untrained.safetensors   TrackDiT depth 2, hidden 64, 4 heads, H = 8, learn_sigma, ResNet18-GN encoder of
                                base width 16 (embedding 128); random non-zero weights (seeded): noise-like tracks.
  policy_untrained.safetensors  ResidualPolicy depth 2, hidden 64, 4 heads, h = 4, encoder width 16, freshly
                                initialised (zero output layers): every residual is exactly zero.
Both carry metadata trained = "false"; the examples say so loudly when they load such a file.

  /usr/bin/python3 tools/make_untrained_models.py [--out tests/data/models]
"""

import argparse
import os
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import t2a_reference_model as ref  # noqa: E402
import t2a_reference_policy as pol  # noqa: E402


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", default=os.path.join(here, "..", "tests", "data", "models"))
    args = p.parse_args()
    os.makedirs(args.out, exist_ok=True)
    torch.manual_seed(0)

    track = ref.TrackDiT(horizon=8, hidden=64, depth=2, num_heads=4, num_points=400, encoder_width=16)
    ref.fill_random(track, torch.Generator().manual_seed(3))
    meta = {"format": "track2act.dit", "architecture": "DiT-NoPosEmb", "hidden_size": 64, "depth": 2, "num_heads": 4,
            "horizon": 8, "learn_sigma": "true", "num_points": 400, "coord_lo": "0.0", "coord_hi": "96.0",
            "has_vision_encoder": "true", "trained": "false", "source": "tools/make_untrained_models.py"}
    tensors = {k: v.detach().float().contiguous() for k, v in track.state_dict().items()}
    ref.write_safetensors(os.path.join(args.out, "track_untrained.safetensors"), tensors, meta)

    policy = pol.ResidualPolicyRef(depth=2, hidden=64, num_heads=4, horizon=8, plan_horizon=4, encoder_width=16)
    pol.export_safetensors(policy, os.path.join(args.out, "policy_untrained.safetensors"),
                           {"trained": "false", "source": "tools/make_untrained_models.py"})
    for name in ("track_untrained.safetensors", "policy_untrained.safetensors"):
        print(f"{name}: {os.path.getsize(os.path.join(args.out, name))} bytes")


if __name__ == "__main__":
    main()
