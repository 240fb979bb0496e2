#!/usr/bin/python3
"""train_tracks.py --color-augment S: each sample's start and goal images get one random RGB channel order and one
gain in [1 - S, 1 + S], the same for both; S = 0 leaves the images as they are. Checks those properties on images
of known colours.
  /usr/bin/python3 tests/tools/test_color_augment.py REPO_ROOT
Exit 0: passed, 1: failed, 77: skipped (no numpy or torch)."""

import os
import sys

try:
    import numpy as np
    import torch  # noqa: F401 (train_tracks imports it)
except ImportError:
    print("skipped: no numpy or torch")
    sys.exit(77)

ROOT = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import train_tracks as tt  # noqa: E402


def main():
    failures = []
    B, S = 64, 0.2
    rgb = np.array([40, 120, 200], dtype=np.uint8)
    initial = np.broadcast_to(rgb, (B, 8, 8, 3)).copy()
    goal = initial.copy()
    goal[:, 2:4, 2:4] = 0  # what moved: black in the goal whatever the colour change

    same_i, same_g = tt.color_augment(initial, goal, np.random.default_rng(0), 0.0)
    if same_i is not initial or same_g is not goal:
        failures.append("strength 0 changed the images")

    out_i, out_g = tt.color_augment(initial, goal, np.random.default_rng(0), S)
    if out_i.dtype != np.uint8 or out_i.shape != initial.shape or out_g.shape != goal.shape:
        failures.append(f"output {out_i.dtype} {out_i.shape}, expected uint8 {initial.shape}")
    orders = set()
    for b in range(B):
        pixel = out_i[b, 0, 0].astype(np.float64)
        if not (out_i[b] == out_i[b, 0, 0]).all():
            failures.append(f"sample {b}: one colour became several")
            break
        unchanged = np.ones((8, 8), dtype=bool)
        unchanged[2:4, 2:4] = False
        if not (out_g[b][unchanged] == out_i[b][unchanged]).all() or out_g[b, 2:4, 2:4].any():
            failures.append(f"sample {b}: the goal image was changed unlike the start image")
            break
        # A channel order and a gain that give this pixel: the largest channel tells the gain.
        perm = tuple(int(c) for c in np.argsort(np.argsort(pixel)))  # rank of each output channel
        source = np.sort(rgb.astype(np.float64))[list(perm)]
        gain = pixel.max() / source.max()
        if not (1 - S - 0.01 <= gain <= 1 + S + 0.01) or np.abs(source * gain - pixel).max() > 1.0:
            failures.append(f"sample {b}: {pixel} is not an order of {rgb} times one gain in [{1 - S}, {1 + S}]")
            break
        orders.add(perm)
    if len(orders) < 4:
        failures.append(f"64 samples drew only {len(orders)} channel orders of 6")

    bright = np.full((32, 4, 4, 3), 250, dtype=np.uint8)
    hi_i, _ = tt.color_augment(bright, bright, np.random.default_rng(3), 0.9)
    if not (hi_i.reshape(32, -1) == 255).all(axis=1).any():
        failures.append("no gain above 1 reached 255: the values wrapped around instead of clipping")

    for f in failures:
        print("FAIL " + f)
    print(f"{len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
