#!/usr/bin/python3
"""Shipped models name no folder of any machine, and the tools that write metadata keep it so:
- every value in models/*.safetensors' metadata is free of absolute paths;
- tools/set_model_metadata.py sets entries and leaves every tensor's bytes as they were, refusing what is not
  KEY=VALUE (exit 2);
- tools/t2a_dataset.py generator_command names a dataset folder by its t2a-make-dataset command without --out
  (checked where numpy, which that module needs, is installed).
  /usr/bin/python3 tests/tools/test_model_metadata.py REPO_ROOT
Exit 0: passed, 1: failed. Standard library only (the generator_command part is skipped without numpy)."""

import glob
import json
import os
import shutil
import struct
import subprocess
import sys
import tempfile

ROOT = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", ".."))
TOOL = os.path.join(ROOT, "tools", "set_model_metadata.py")


def header_and_data(path):
    with open(path, "rb") as f:
        (n,) = struct.unpack("<Q", f.read(8))
        header = json.loads(f.read(n).decode("utf-8"))
        return header, f.read()


def tensor_bytes(path):
    header, data = header_and_data(path)
    return {k: data[v["data_offsets"][0]:v["data_offsets"][1]] for k, v in header.items() if k != "__metadata__"}


def absolute_paths(text):
    return [w for w in text.replace(";", " ").replace("=", " ").split() if w.startswith("/")]


def main():
    failures = []
    models = sorted(glob.glob(os.path.join(ROOT, "models", "*.safetensors")))
    if not models:
        failures.append("no models/*.safetensors found")
    for path in models:
        meta = header_and_data(path)[0].get("__metadata__", {})
        for key, value in meta.items():
            if absolute_paths(value):
                failures.append(f"{os.path.basename(path)}: metadata '{key}' names {absolute_paths(value)}")

    with tempfile.TemporaryDirectory() as tmp:
        copy = os.path.join(tmp, "m.safetensors")
        shutil.copy(os.path.join(ROOT, "tests", "data", "nn", "dit_small.safetensors"), copy)
        before = tensor_bytes(copy)
        r = subprocess.run([sys.executable, TOOL, copy, "dataset=t2a-make-dataset --seed 1", "note=a=b"],
                           capture_output=True, text=True)
        if r.returncode != 0:
            failures.append(f"set_model_metadata failed: {r.stderr}")
        else:
            header, _ = header_and_data(copy)
            meta = header.get("__metadata__", {})
            if meta.get("dataset") != "t2a-make-dataset --seed 1" or meta.get("note") != "a=b":
                failures.append(f"metadata not set: {meta}")
            if tensor_bytes(copy) != before:
                failures.append("set_model_metadata changed a tensor's bytes")
            with open(copy, "rb") as f:
                (n,) = struct.unpack("<Q", f.read(8))
            if n % 8 != 0:
                failures.append(f"header of {n} bytes: the tensors do not start 8-byte aligned")
        r = subprocess.run([sys.executable, TOOL, copy, "no-equals-sign"], capture_output=True, text=True)
        if r.returncode != 2 or "KEY=VALUE" not in r.stderr:
            failures.append(f"a malformed entry: exit {r.returncode}, {r.stderr!r}")

        try:
            import numpy  # noqa: F401  (t2a_dataset needs it)
        except ImportError:
            print("generator_command: skipped (no numpy)")
        else:
            sys.path.insert(0, os.path.join(ROOT, "tools"))
            import t2a_dataset as ds
            folder = os.path.join(tmp, "tracks7")
            os.makedirs(folder)
            with open(os.path.join(folder, "manifest.json"), "w") as f:
                json.dump({"format": "track2act.dataset", "version": 1,
                           "command": "/some/build/examples/t2a-make-dataset --out /data/tracks7 --seed 7"}, f)
            got = ds.generator_command(folder)
            if got != "t2a-make-dataset --seed 7":
                failures.append(f"generator_command: {got!r}")
            if ds.generator_command(os.path.join(tmp, "missing") + "/") != "missing":
                failures.append("generator_command of a folder without a manifest is not its name")

    for f in failures:
        print("FAIL:", f)
    print("passed" if not failures else f"{len(failures)} failure(s)")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
