#!/usr/bin/python3
"""train_tracks.py --moving-weight W: points whose final displacement is at least 2 px (the evaluation's moving
points) weigh 1 + W in the loss, the others 1. Checks the weights, that uniform weights give the unweighted loss
(any scale), and that other weights change it.
  /usr/bin/python3 tests/tools/test_moving_weight.py REPO_ROOT
Exit 0: passed, 1: failed, 77: skipped (no torch)."""

import os
import sys

try:
    import numpy as np
    import torch
except ImportError:
    print("skipped: no numpy or torch")
    sys.exit(77)

ROOT = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import t2a_reference_model as ref  # noqa: E402
import train_tracks as tt  # noqa: E402


def main():
    failures = []
    H = 3
    # Final displacements 0, 1.9, 2.0 and 5 px (the step between is arbitrary).
    tracks = np.zeros((1, 4, H, 2), dtype=np.float32)
    tracks[0, :, :, 0] = 10.0
    tracks[0, 1, -1, 0] += 1.9
    tracks[0, 2, -1, 1] += 2.0
    tracks[0, 3, 1:, :] += np.array([3.0, 4.0])
    w = tt.moving_point_weights(tracks, 4.0)
    if w is None or not torch.equal(w, torch.tensor([[1.0, 1.0, 5.0, 5.0]])):
        failures.append(f"moving_point_weights: {w}, expected [[1, 1, 5, 5]]")
    if tt.moving_point_weights(tracks, 0.0) is not None:
        failures.append("moving_point_weights with W = 0 is not None (the unweighted loss)")

    torch.manual_seed(0)
    B, P = 2, 6
    model = ref.TrackDiT(horizon=H, hidden=32, depth=1, num_heads=2, num_points=P, learn_sigma=True,
                         pos_embed=False, with_vision_encoder=False, y_dim=8)
    for q in model.parameters():  # adaLN-Zero starts at zero: give every layer some output
        torch.nn.init.normal_(q, std=0.2)
    sch = tt.Schedule(1000)
    x0 = torch.randn(B, 2 * H, P)
    z = torch.randn(B, 8)
    t = torch.tensor([3, 500])
    noise = torch.randn(B, 2 * H, P)
    with torch.no_grad():
        plain = tt.diffusion_loss(model, sch, x0, z, t, noise)
        ones = tt.diffusion_loss(model, sch, x0, z, t, noise, point_weight=torch.full((B, P), 3.0))
        skew = torch.ones(B, P)
        skew[:, 0] = 10.0
        skewed = tt.diffusion_loss(model, sch, x0, z, t, noise, point_weight=skew)
    for name, a, b in zip(("loss", "mse", "vb"), plain, ones):
        if not torch.allclose(a, b, rtol=1e-5, atol=1e-7):
            failures.append(f"uniform weights change {name}: {b.item()} against {a.item()}")
    if torch.allclose(plain[1], skewed[1], rtol=1e-4):
        failures.append(f"a weight of 10 on point 0 leaves the mse unchanged ({plain[1].item()})")
    for f in failures:
        print("FAIL " + f)
    print(f"{len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
