#!/usr/bin/env python3
"""Sets metadata entries of a safetensors file in place; the tensors' bytes stay as they are.

Used to keep shipped models' metadata free of a machine's paths (a dataset is named by the command that generates
it, tools/t2a_dataset.py generator_command). Standard library only.
Usage: python3 tools/set_model_metadata.py FILE KEY=VALUE [KEY=VALUE ...]
       python3 tools/set_model_metadata.py FILE --print
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import t2a_safetensors  # noqa: E402


def read_header(path):
    """-> (header dict, the data section's bytes)."""
    with open(path, "rb") as f:
        raw = f.read()
    header, base = t2a_safetensors.parse_header(raw, path)
    return header, raw[base:]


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
    t2a_safetensors.write_raw(path, header, data, atomic=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
