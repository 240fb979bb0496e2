#!/usr/bin/python3
"""Writes safetensors files from Python for the C++ interop test (tests/io/test_safetensors_interop.cpp).

plain.safetensors is written with nothing but `struct` and `json`; torch.safetensors (only when
python3-torch is installed) holds tensors made by torch and serialised from their raw storage.
Beside each file, NAME.expected.json lists every tensor's dtype, shape, raw bytes (hex) and its
values as float64 (exact for every dtype used), so the C++ side can check bytes and conversions.

Usage: /usr/bin/python3 tools/write_safetensors_samples.py [OUT_DIR]   (default tests/data/safetensors)
"""
import json
import math
import os
import struct
import sys

DTYPE_FORMAT = {"F64": "d", "F32": "f", "F16": "e", "I64": "q", "I32": "i", "I16": "h", "I8": "b", "U8": "B",
                "BOOL": "?"}


def serialize(tensors, metadata):
    """tensors: list of (name, dtype, shape, raw bytes). Returns the file's bytes."""
    header, offset = {}, 0
    for name, dtype, shape, raw in tensors:
        header[name] = {"dtype": dtype, "shape": shape, "data_offsets": [offset, offset + len(raw)]}
        offset += len(raw)
    if metadata:
        header["__metadata__"] = metadata
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    return struct.pack("<Q", len(text)) + text + b"".join(raw for _, _, _, raw in tensors)


def bf16_bits(value):
    """bfloat16 bit pattern of a float that bfloat16 represents exactly (upper half of its float32)."""
    bits = struct.unpack("<I", struct.pack("<f", value))[0]
    assert bits & 0xFFFF == 0, value
    return bits >> 16


def plain_tensors():
    tensors = []

    def add(name, dtype, shape, values):
        raw = struct.pack("<%d%s" % (len(values), DTYPE_FORMAT[dtype]), *values)
        tensors.append((name, dtype, shape, raw))

    add("weights.f32", "F32", [2, 3], [0.1 * i - 0.25 for i in range(6)])
    add("weights.f64", "F64", [4], [math.pi, -math.e, 1e-300, 12345.678])
    add("half", "F16", [5], [1.0, -2.5, 6.103515625e-05, 5.960464477539063e-08, 65504.0])
    add("index.i64", "I64", [3], [-(2 ** 40), 0, 2 ** 40])
    add("index.i32", "I32", [2, 2], [-7, 7, 2 ** 31 - 1, -(2 ** 31)])
    add("small.i8", "I8", [3], [-128, 0, 127])
    add("bytes.u8", "U8", [4], [0, 1, 128, 255])
    add("mask", "BOOL", [3], [True, False, True])
    add("empty", "F32", [0, 3], [])
    bf = [1.0, -3.0, 0.15625, 256.0]
    tensors.append(("brain.bf16", "BF16", [4], struct.pack("<4H", *[bf16_bits(v) for v in bf])))
    return tensors


def torch_tensors():
    import torch
    g = torch.Generator().manual_seed(7)
    made = {
        "conv.weight": (torch.randn(4, 3, 3, 3, generator=g), "F32"),
        "linear.bias": (torch.randn(5, generator=g).double(), "F64"),
        "linear.half": (torch.randn(6, generator=g).half(), "F16"),
        "linear.bf16": (torch.randn(6, generator=g).bfloat16(), "BF16"),
        "steps": (torch.arange(-3, 5, dtype=torch.int64), "I64"),
        "labels": (torch.tensor([1, -2, 3], dtype=torch.int32), "I32"),
    }
    tensors = []
    for name, (t, dtype) in made.items():
        t = t.contiguous()
        raw_view = t.view(torch.int16) if t.dtype == torch.bfloat16 else t  # numpy has no bfloat16
        tensors.append((name, dtype, list(t.shape), raw_view.numpy().tobytes()))
    return tensors


def values_of(dtype, raw):
    if dtype == "BF16":
        halves = struct.unpack("<%dH" % (len(raw) // 2), raw)
        return [struct.unpack("<f", struct.pack("<I", h << 16))[0] for h in halves]
    fmt = DTYPE_FORMAT[dtype]
    count = len(raw) // struct.calcsize(fmt)
    return [float(v) for v in struct.unpack("<%d%s" % (count, fmt), raw)]


def write(out_dir, stem, tensors, metadata):
    with open(os.path.join(out_dir, stem + ".safetensors"), "wb") as f:
        f.write(serialize(tensors, metadata))
    expected = {"metadata": metadata, "tensors": [
        {"name": n, "dtype": d, "shape": s, "hex": raw.hex(), "values": values_of(d, raw)} for n, d, s, raw in tensors]}
    with open(os.path.join(out_dir, stem + ".expected.json"), "w") as f:
        json.dump(expected, f, indent=1)
        f.write("\n")
    print("wrote", stem, "with", len(tensors), "tensors")


def main():
    out_dir = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "tests", "data",
                                                                 "safetensors")
    os.makedirs(out_dir, exist_ok=True)
    write(out_dir, "plain", plain_tensors(), {"writer": "struct+json", "note": "track2act interop sample"})
    try:
        import torch
    except ImportError:
        print("python3-torch not installed: torch.safetensors not written")
        return
    write(out_dir, "torch", torch_tensors(), {"writer": "torch " + torch.__version__.split("+")[0]})


if __name__ == "__main__":
    main()
