#!/usr/bin/python3
"""Converts a Track2Act PyTorch checkpoint (.pt / .pth) to safetensors for the C++ track predictor.

  /usr/bin/python3 tools/convert_checkpoint.py IN.pt OUT.safetensors [--num-heads 16] [--horizon 8] [--dtype bf16]

Accepts a plain state_dict, or a dict holding it under 'ema' (preferred when present) or 'model'; a 'module.'
prefix (DataParallel) is removed. Every tensor name must belong to the layout of docs/design.md §3 (vision_encoder,
x_embedder, t_embedder, y_embedder, pos_embed, blocks, final_layer); anything else is refused with its name.
Tensors are written as float32 (--dtype f16 / bf16: half the size; the C++ loader widens them, and its bf16 path
rounds fp32 weights to the same values) with metadata: dtype, format, architecture, hidden_size, depth, num_heads, horizon,
learn_sigma, num_points, coord_lo, coord_hi. Defaults are the released configuration (DiT-L/2-NoPosEmb: 16 heads,
H = 8, 400 points, coordinates normalised over 0..96). The released reference weights are licensed CC-BY-NC 4.0.

The file is read with torch.load(weights_only=True) where this torch supports it; a checkpoint that pickles other
objects is then refused unless --trust-pickle is given (only for files from a source you trust).
"""

import argparse
import inspect
import os
import pickle
import re
import sys

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from t2a_reference_model import write_safetensors  # noqa: E402

KNOWN = [
    r"vision_encoder\.(conv1|bn1)\.(weight|bias)",
    r"vision_encoder\.layer[1-4]\.[01]\.(conv1|conv2|bn1|bn2)\.(weight|bias)",
    r"vision_encoder\.layer[1-4]\.0\.downsample\.[01]\.(weight|bias)",
    r"x_embedder\.(weight|bias)",
    r"t_embedder\.mlp\.[02]\.(weight|bias)",
    r"y_embedder\.(weight|bias)",
    r"pos_embed",
    r"blocks\.\d+\.(attn\.qkv|attn\.proj|mlp\.fc1|mlp\.fc2|adaLN_modulation\.1)\.(weight|bias)",
    r"final_layer\.(linear|adaLN_modulation\.1)\.(weight|bias)",
]
REQUIRED = ["x_embedder.weight", "t_embedder.mlp.0.weight", "t_embedder.mlp.2.weight", "y_embedder.weight",
            "blocks.0.attn.qkv.weight", "final_layer.linear.weight", "final_layer.adaLN_modulation.1.weight"]


class ConversionError(Exception):
    pass


def load_checkpoint(path, trust_pickle):
    kwargs = {"map_location": "cpu"}
    supports_weights_only = "weights_only" in inspect.signature(torch.load).parameters
    if supports_weights_only and not trust_pickle:
        kwargs["weights_only"] = True
    try:
        return torch.load(path, **kwargs)
    except Exception as e:  # noqa: BLE001 - torch raises several types here
        # weights_only refuses other pickled objects with an UnpicklingError; a truncated or corrupt file fails
        # earlier (the zip archive or the pickle stream cannot be read), with or without weights_only.
        if kwargs.get("weights_only") and isinstance(e, pickle.UnpicklingError):
            raise ConversionError(
                f"{path}: torch.load(weights_only=True) refused the file ({type(e).__name__}: {e}). It pickles objects "
                "other than tensors; if you trust its source, run again with --trust-pickle") from e
        raise ConversionError(f"{path}: cannot be read by torch.load: {type(e).__name__}: {e}") from e


def is_state_dict(obj):
    return isinstance(obj, dict) and len(obj) > 0 and all(isinstance(v, torch.Tensor) for v in obj.values())


def find_state_dict(obj, path):
    if is_state_dict(obj):
        return obj, "plain state_dict"
    if isinstance(obj, dict):
        for key in ("ema", "model"):
            if key in obj and is_state_dict(obj[key]):
                return obj[key], f"state_dict under '{key}'"
        keys = ", ".join(repr(k) for k in list(obj.keys())[:12])
        raise ConversionError(f"{path}: unknown checkpoint layout: a dict with keys {keys}; expected a state_dict, "
                              "or one under 'ema' or 'model'")
    raise ConversionError(f"{path}: unknown checkpoint layout: a {type(obj).__name__}, expected a dict")


def check_dit_shapes(state, hidden, in_channels, out_channels, depth, path):
    """Every DiT tensor has the shape the architecture implies (hidden size h, 2H channels, MLP width m shared by the
    blocks), every block 0..depth-1 is complete, and every value is finite; else a ConversionError naming the tensor."""
    h = hidden
    mlp = state["blocks.0.mlp.fc1.weight"].shape[0] if "blocks.0.mlp.fc1.weight" in state else None
    expected = {"x_embedder.weight": (h, in_channels), "x_embedder.bias": (h,), "t_embedder.mlp.0.bias": (h,),
                "t_embedder.mlp.2.weight": (h, h), "t_embedder.mlp.2.bias": (h,), "y_embedder.bias": (h,),
                "final_layer.linear.weight": (out_channels, h), "final_layer.linear.bias": (out_channels,),
                "final_layer.adaLN_modulation.1.weight": (2 * h, h), "final_layer.adaLN_modulation.1.bias": (2 * h,)}
    for i in range(depth):
        b = f"blocks.{i}."
        expected.update({b + "attn.qkv.weight": (3 * h, h), b + "attn.qkv.bias": (3 * h,),
                         b + "attn.proj.weight": (h, h), b + "attn.proj.bias": (h,),
                         b + "mlp.fc1.weight": (mlp, h), b + "mlp.fc1.bias": (mlp,),
                         b + "mlp.fc2.weight": (h, mlp), b + "mlp.fc2.bias": (h,),
                         b + "adaLN_modulation.1.weight": (6 * h, h), b + "adaLN_modulation.1.bias": (6 * h,)})
    for name, shape in expected.items():
        if name.startswith("blocks.") and name not in state:
            raise ConversionError(f"{path}: block {name.split('.')[1]} of {depth} is incomplete: missing '{name}'")
        if name in state and tuple(state[name].shape) != shape:
            raise ConversionError(f"{path}: tensor '{name}' has shape {tuple(state[name].shape)}, expected {shape} "
                                  f"(hidden {h}, {in_channels} input channels)")
    for name in ("t_embedder.mlp.0.weight", "y_embedder.weight"):
        shape = tuple(state[name].shape)
        if len(shape) != 2 or shape[0] != h:
            raise ConversionError(f"{path}: tensor '{name}' has shape {shape}, expected ({h}, n)")
    for name, tensor in state.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            raise ConversionError(f"{path}: tensor '{name}' holds NaN or infinite values")


DTYPES = {"f32": torch.float32, "f16": torch.float16, "bf16": torch.bfloat16}


def convert(state, args):
    if all(k.startswith("module.") for k in state):
        state = {k[len("module."):]: v for k, v in state.items()}
    unknown = [k for k in state if not any(re.fullmatch(p, k) for p in KNOWN)]
    if unknown:
        shown = ", ".join(f"'{k}'" for k in unknown[:10])
        more = f" ({len(unknown)} in all)" if len(unknown) > 10 else ""
        raise ConversionError(f"{args.input}: tensors outside the Track2Act DiT layout: {shown}{more}")
    missing = [k for k in REQUIRED if k not in state]
    if missing:
        raise ConversionError(f"{args.input}: not a Track2Act DiT checkpoint: missing {', '.join(missing)}")
    hidden, in_channels = state["x_embedder.weight"].shape
    depth = 1 + max(int(re.match(r"blocks\.(\d+)\.", k).group(1)) for k in state if k.startswith("blocks."))
    out_channels = state["final_layer.linear.weight"].shape[0]
    if in_channels % 2:
        raise ConversionError(f"{args.input}: x_embedder takes {in_channels} channels, not 2H")
    horizon = in_channels // 2
    if args.horizon is not None and args.horizon != horizon:
        raise ConversionError(f"{args.input}: --horizon {args.horizon}, but x_embedder takes {in_channels} = 2 x "
                              f"{horizon} channels")
    if out_channels not in (in_channels, 2 * in_channels):
        raise ConversionError(f"{args.input}: final_layer.linear gives {out_channels} channels for {in_channels} inputs")
    if hidden % args.num_heads:
        raise ConversionError(f"{args.input}: hidden size {hidden} does not split into {args.num_heads} heads")
    check_dit_shapes(state, hidden, in_channels, out_channels, depth, args.input)
    num_points = args.points
    if "pos_embed" in state:
        shape = tuple(state["pos_embed"].shape)
        if len(shape) != 3 or shape[0] != 1 or shape[2] != hidden:
            raise ConversionError(f"{args.input}: pos_embed has shape {shape}, expected (1, P, {hidden})")
        num_points = shape[1]
    dtype = DTYPES[args.dtype]
    tensors = {k: v.detach().to(torch.float32).to(dtype).contiguous() for k, v in state.items()}
    for k, v in tensors.items():
        if not torch.isfinite(v.float()).all():
            raise ConversionError(f"{args.input}: tensor '{k}' overflows {args.dtype} (values beyond its range)")
    metadata = {
        "format": "track2act.dit",
        "dtype": args.dtype,
        "architecture": "DiT-PosEmb" if "pos_embed" in state else "DiT-NoPosEmb",
        "hidden_size": hidden,
        "depth": depth,
        "num_heads": args.num_heads,
        "horizon": horizon,
        "learn_sigma": "true" if out_channels == 2 * in_channels else "false",
        "num_points": num_points,
        "coord_lo": repr(float(args.coord_lo)),
        "coord_hi": repr(float(args.coord_hi)),
        "has_vision_encoder": "true" if any(k.startswith("vision_encoder.") for k in state) else "false",
        "source": os.path.basename(args.input),
    }
    return tensors, metadata


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("input", help="PyTorch checkpoint (.pt / .pth)")
    parser.add_argument("output", help="safetensors file to write")
    parser.add_argument("--num-heads", type=int, default=16, help="attention heads (default 16, the released model)")
    parser.add_argument("--horizon", type=int, default=None, help="track horizon H; checked against the weights")
    parser.add_argument("--points", type=int, default=400, help="query points (default 400 = 20x20)")
    parser.add_argument("--coord-lo", type=float, default=0.0, help="lower bound of the coordinate normalisation")
    parser.add_argument("--coord-hi", type=float, default=96.0, help="upper bound of the coordinate normalisation")
    parser.add_argument("--dtype", choices=sorted(DTYPES), default="f32",
                        help="storage type of the tensors (default f32; bf16 and f16 halve the file)")
    parser.add_argument("--trust-pickle", action="store_true",
                        help="allow full unpickling (arbitrary code!) for checkpoints weights_only cannot read")
    args = parser.parse_args(argv)
    if args.num_heads <= 0:
        parser.error("--num-heads must be positive")
    try:
        obj = load_checkpoint(args.input, args.trust_pickle)
        state, where = find_state_dict(obj, args.input)
        tensors, metadata = convert(state, args)
    except ConversionError as e:
        print(f"convert_checkpoint: {e}", file=sys.stderr)
        return 2
    write_safetensors(args.output, tensors, metadata)
    print(f"{args.input} ({where}): {len(tensors)} tensors, {metadata['architecture']}, depth {metadata['depth']}, "
          f"hidden {metadata['hidden_size']}, {metadata['num_heads']} heads, H = {metadata['horizon']} -> {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
