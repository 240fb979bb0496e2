#!/usr/bin/env python3
"""Sets metadata entries of a safetensors file in place; the tensors' bytes stay as they are.

Used to keep shipped models' metadata free of a machine's paths (a dataset is named by the command that generates
it, tools/t2a_dataset.py generator_command). Standard library only.
Usage: python3 tools/set_model_metadata.py FILE KEY=VALUE [KEY=VALUE ...]
       python3 tools/set_model_metadata.py FILE --print
"""
import json
import os
import struct
import sys

MAX_HEADER = 100 << 20  # the C++ reader's bound (io/safetensors.hpp)


def read_header(path):
    with open(path, "rb") as f:
        raw = f.read(8)
        if len(raw) != 8:
            raise ValueError(f"{path}: shorter than a safetensors header")
        (n,) = struct.unpack("<Q", raw)
        if n > MAX_HEADER:
            raise ValueError(f"{path}: header of {n} bytes is larger than {MAX_HEADER}")
        header = json.loads(f.read(n).decode("utf-8"))
        data = f.read()
    if not isinstance(header, dict):
        raise ValueError(f"{path}: the header is not a JSON object")
    return header, data


def write(path, header, data):
    text = json.dumps(header, separators=(",", ":")).encode("utf-8")
    text += b" " * ((8 - len(text) % 8) % 8)  # the tensors start 8-byte aligned
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        f.write(data)
    os.replace(tmp, path)


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    path = argv[1]
    header, data = read_header(path)
    meta = header.setdefault("__metadata__", {})
    if argv[2:] == ["--print"]:
        for k, v in meta.items():
            print(f"{k} = {v}")
        return 0
    for entry in argv[2:]:
        key, sep, value = entry.partition("=")
        if not sep or not key:
            print(f"set_model_metadata: '{entry}' is not KEY=VALUE", file=sys.stderr)
            return 2
        meta[key] = value
    write(path, header, data)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
