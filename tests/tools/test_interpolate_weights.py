#!/usr/bin/python3
"""tools/interpolate_weights.py: (1 - alpha) A + alpha B tensor by tensor, a tensor only B has counts as zero in A,
and a tensor only A has, other shapes, other architectures or an alpha outside [0, 1] are refused (exit 2).
  /usr/bin/python3 tests/tools/test_interpolate_weights.py REPO_ROOT
Exit 0: passed, 1: failed, 77: skipped (no numpy or torch)."""

import os
import subprocess
import sys
import tempfile

try:
    import numpy as np
    import torch
except ImportError:
    print("skipped: no numpy or torch")
    sys.exit(77)

ROOT = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import t2a_dataset as ds  # noqa: E402
import t2a_reference_model as ref  # noqa: E402

TOOL = os.path.join(ROOT, "tools", "interpolate_weights.py")


def write(path, tensors, arch="track2act-residual-policy"):
    ref.write_safetensors(path, {k: torch.tensor(v, dtype=torch.float32) for k, v in tensors.items()},
                          {"architecture": arch, "mode": "residual"})


def run(*args):
    return subprocess.run([sys.executable, TOOL, *args], capture_output=True, text=True)


def main():
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        a, b, out = (os.path.join(tmp, n) for n in ("a.safetensors", "b.safetensors", "out.safetensors"))
        write(a, {"w": [[1.0, 2.0], [3.0, 4.0]]})
        write(b, {"w": [[3.0, 2.0], [1.0, 0.0]], "point_embedder.weight": [4.0, -8.0]})
        r = run(a, b, "--alpha", "0.25", "--out", out)
        if r.returncode != 0:
            failures.append(f"exit {r.returncode}: {r.stderr}")
        else:
            t, meta = ds.read_safetensors(out)
            if not np.allclose(np.asarray(t["w"]), [[1.5, 2.0], [2.5, 3.0]]):
                failures.append(f"w = {np.asarray(t['w']).tolist()}, expected 0.75 A + 0.25 B")
            if not np.allclose(np.asarray(t["point_embedder.weight"]), [1.0, -2.0]):
                failures.append("a tensor only B has is not 0.25 of B's")
            if "interpolated" not in meta or meta.get("architecture") != "track2act-residual-policy":
                failures.append(f"metadata {meta}")
        write(os.path.join(tmp, "c.safetensors"), {"w": [1.0, 2.0, 3.0, 4.0]})
        write(os.path.join(tmp, "d.safetensors"), {"w": [[1.0, 2.0], [3.0, 4.0]]}, arch="DiT-NoPosEmb")
        for args, needle in (((b, a), "only in the first"), ((a, os.path.join(tmp, "c.safetensors")), "shapes"),
                             ((a, os.path.join(tmp, "d.safetensors")), "architectures"), ((a, b), "alpha")):
            alpha = "1.5" if needle == "alpha" else "0.5"
            r = run(*args, "--alpha", alpha, "--out", out)
            if r.returncode != 2 or needle not in r.stderr:
                failures.append(f"{needle}: exit {r.returncode}, stderr {r.stderr.strip()!r}")
    for f in failures:
        print("FAILED:", f)
    print("passed" if not failures else f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
