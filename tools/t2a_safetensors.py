"""The safetensors codec of the Python tools (standard library only): the header's framing (an 8-byte little-endian
length, the JSON header padded to 8 bytes so that the tensors start aligned) and its reading, checked as the C++
reader (io/safetensors.hpp) checks it. The tensor libraries' writers (t2a_reference_model for torch, t2a_dataset
for NumPy) and tools/set_model_metadata.py share it.
"""
import json
import os
import struct

MAX_HEADER = 100 << 20  # the C++ reader's bound


def encode_header(header):
    """The header dict -> its bytes in the file: length, JSON, padding."""
    text = json.dumps(header, separators=(",", ":")).encode("utf-8")
    text += b" " * ((8 - len(text) % 8) % 8)
    return struct.pack("<Q", len(text)) + text


def write(path, tensors, metadata=None):
    """tensors: (name, dtype such as "F32", shape, bytes) in file order; metadata: str -> str (values made str)."""
    header = {}
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    offset = 0
    for name, dtype, shape, data in tensors:
        header[name] = {"dtype": dtype, "shape": list(shape), "data_offsets": [offset, offset + len(data)]}
        offset += len(data)
    write_raw(path, header, b"".join(t[3] for t in tensors))


def write_raw(path, header, data, atomic=False):
    """A header dict and the data section as they are; atomic: through a temporary file and a rename."""
    target = path + ".tmp" if atomic else path
    with open(target, "wb") as f:
        f.write(encode_header(header))
        f.write(data)
    if atomic:
        os.replace(target, path)


def parse_header(raw, path, error=ValueError):
    """The file's bytes -> (header dict, offset of the data section); `error` raised, naming the file, for a file
    that is short, whose header length runs past it, or whose header is not a JSON object."""
    if len(raw) < 8:
        raise error(f"{path}: {len(raw)} bytes, too short for a safetensors file (truncated?)")
    (n,) = struct.unpack("<Q", raw[:8])
    if n > MAX_HEADER:
        raise error(f"{path}: header of {n} bytes is larger than {MAX_HEADER}")
    if 8 + n > len(raw):
        raise error(f"{path}: header length {n} exceeds the file size {len(raw)} (truncated?)")
    try:
        header = json.loads(raw[8:8 + n].decode("utf-8"))
    except ValueError as e:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise error(f"{path}: the header is not valid JSON ({e})") from None
    if not isinstance(header, dict):
        raise error(f"{path}: the header is not a JSON object")
    return header, 8 + n
