#!/usr/bin/python3
"""Interpolates two weight files of the same network: out = (1 - alpha) * A + alpha * B, tensor by tensor (WiSE-FT,
Wortsman et al. 2022: a fine-tuned model interpolated with the model it started from keeps more of the start's
robustness to inputs unlike the fine-tuning data). A tensor that only B has (an opt-in extension whose parameters
start at zero, e.g. the policy's point_embedder) is taken as zero in A. B's metadata is kept, with the
interpolation recorded.

  /usr/bin/python3 tools/interpolate_weights.py A.safetensors B.safetensors --alpha 0.5 --out OUT.safetensors
"""

import argparse
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import t2a_dataset as ds  # noqa: E402
import t2a_reference_model as ref  # noqa: E402


def interpolate(a, b, alpha):
    """{name: array} of (1 - alpha) a + alpha b; names only in b count as zero in a. ValueError naming a tensor that
    only a has or whose shapes differ."""
    only_a = sorted(set(a) - set(b))
    if only_a:
        raise ValueError(f"tensors only in the first file: {only_a[:3]}")
    out = {}
    for name, vb in b.items():
        va = a.get(name)
        if va is None:
            va = np.zeros_like(vb)
        if va.shape != vb.shape:
            raise ValueError(f"tensor '{name}' has shapes {va.shape} and {vb.shape}")
        out[name] = ((1.0 - alpha) * va.astype(np.float64) + alpha * vb.astype(np.float64)).astype(np.float32)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("a")
    p.add_argument("b")
    p.add_argument("--alpha", type=float, required=True, help="weight of B, in [0, 1]")
    p.add_argument("--out", required=True)
    args = p.parse_args()
    if not 0.0 <= args.alpha <= 1.0:
        print(f"interpolate_weights: --alpha {args.alpha} is not in [0, 1]", file=sys.stderr)
        return 2
    try:
        ta, ma = ds.read_safetensors(args.a)
        tb, mb = ds.read_safetensors(args.b)
        if ma.get("architecture") != mb.get("architecture"):
            raise ValueError(f"architectures differ: {ma.get('architecture')!r} and {mb.get('architecture')!r}")
        out = interpolate({k: np.asarray(v) for k, v in ta.items()}, {k: np.asarray(v) for k, v in tb.items()},
                          args.alpha)
    except (ValueError, ds.DatasetError) as e:
        print(f"interpolate_weights: {e}", file=sys.stderr)
        return 2
    import torch  # write_safetensors takes torch tensors

    meta = dict(mb)
    meta["interpolated"] = f"{1 - args.alpha:g} x {os.path.basename(args.a)} + {args.alpha:g} x {os.path.basename(args.b)}"
    ref.write_safetensors(args.out, {k: torch.from_numpy(v) for k, v in out.items()}, meta)
    print(f"wrote {args.out}: {meta['interpolated']}, {len(out)} tensors")
    return 0


if __name__ == "__main__":
    sys.exit(main())
