#!/usr/bin/python3
"""train_residual.py --point-features with --init from a policy without them: load_init takes every other tensor,
the zero-initialised point_embedder keeps the policy's outputs exactly, a missing tensor of another kind is still
refused, and the exported file declares the stages in its metadata.
  /usr/bin/python3 tests/tools/test_policy_point_features.py REPO_ROOT
Exit 0: passed, 1: failed, 77: skipped (no torch)."""

import os
import sys
import tempfile

try:
    import numpy as np  # noqa: F401 (train_residual needs it)
    import torch
except ImportError:
    print("skipped: no numpy or torch")
    sys.exit(77)

ROOT = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import t2a_dataset as ds  # noqa: E402
import t2a_reference_model as ref  # noqa: E402
import t2a_reference_policy as pol  # noqa: E402
import train_residual as tr  # noqa: E402

SIZE = {"depth": 1, "hidden": 32, "num_heads": 4, "horizon": 4, "plan_horizon": 2, "encoder_width": 16}


def main():
    failures = []
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(3)
    plain = pol.ResidualPolicyRef(**SIZE)
    ref.fill_random(plain, g)
    plain.eval()
    tracks = torch.rand((2, 8, 9), generator=g) * 2 - 1
    plan = torch.rand((2, 2, 10), generator=g)
    step = torch.tensor([3.0, 11.0])
    cur = torch.rand((2, 3, 128, 128), generator=g) * 255
    goal = torch.rand((2, 3, 128, 128), generator=g) * 255
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "plain.safetensors")
        pol.export_safetensors(plain, path)
        extended = pol.ResidualPolicyRef(point_features=("layer2", "layer3"), **SIZE)
        tr.load_init(extended, path, "residual")
        extended.eval()
        with torch.no_grad():
            a = plain.predict(tracks, plan, step, cur, goal)
            b = extended.predict(tracks, plan, step, cur, goal)
        if not torch.equal(a, b):
            failures.append(f"the extended policy differs from its start by {float((a - b).abs().max())}")
        if float(a.abs().max()) == 0.0:
            failures.append("the random policy returns zero: the comparison proves nothing")
        if extended.point_embedder.weight.shape != (32, 2 * (32 + 64)):
            failures.append(f"point_embedder shape {tuple(extended.point_embedder.weight.shape)}, expected (32, 192)")
        # Trained, the features change the output.
        with torch.no_grad():
            extended.point_embedder.weight.normal_(0, 0.1, generator=g)
            c = extended.predict(tracks, plan, step, cur, goal)
        if torch.equal(a, c):
            failures.append("a non-zero point_embedder leaves the output unchanged")
        out = os.path.join(tmp, "extended.safetensors")
        pol.export_safetensors(extended, out)
        tensors, meta = ds.read_safetensors(out)
        if meta.get("point_features") != "layer2,layer3" or "point_embedder.weight" not in tensors:
            failures.append(f"exported metadata point_features = {meta.get('point_features')!r}")
        # Only the extension's tensors may be missing.
        broken = os.path.join(tmp, "broken.safetensors")
        ref.write_safetensors(broken, {k: v for k, v in extended.state_dict().items() if not k.startswith("plan_")},
                              extended.metadata())
        try:
            tr.load_init(pol.ResidualPolicyRef(point_features=("layer2", "layer3"), **SIZE), broken, "residual")
            failures.append("load_init accepted a file without the plan embedder")
        except ds.DatasetError as e:
            if "plan_" not in str(e):
                failures.append(f"load_init's error does not name the missing tensor: {e}")
    for f in failures:
        print("FAILED:", f)
    print("passed" if not failures else f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
