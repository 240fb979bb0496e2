#!/usr/bin/python3
"""tools/t2a_dataset.py refuses datasets that disagree with their manifest or with themselves, naming the shard
(and the tensor): corrupted copies of the synthetic dataset. Then train_tracks.py and train_residual.py turn such
an error into one line on stderr and exit code 2 (that part only where torch is installed).
  /usr/bin/python3 tests/tools/test_dataset_validation.py REPO_ROOT
Exit 0: passed, 1: failed, 77: skipped (no numpy)."""

import json
import os
import shutil
import subprocess
import sys
import tempfile

try:
    import numpy as np
except ImportError:
    print("skipped: no numpy")
    sys.exit(77)

ROOT = os.path.abspath(sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", ".."))
sys.path.insert(0, os.path.join(ROOT, "tools"))
import t2a_dataset as ds  # noqa: E402

TRACKS, DEMOS = "tracks_000.safetensors", "demos_000.safetensors"


# ---- corruptions: each returns a function that spoils a copy of the synthetic dataset (its folder) -----------

def manifest(change):
    """change(manifest dict) edits it in place."""
    def corrupt(folder):
        path = os.path.join(folder, "manifest.json")
        with open(path) as f:
            m = json.load(f)
        change(m)
        with open(path, "w") as f:
            json.dump(m, f)
    return corrupt


def entry(key, **fields):
    """The manifest's first entry of list `key` with fields set (a value None removes the field)."""
    def change(m):
        for k, v in fields.items():
            if v is None:
                del m[key][0][k]
            else:
                m[key][0][k] = v
    return manifest(change)


def drop(key):
    return manifest(lambda m: m.pop(key))


def tensors(name, **changes):
    """Rewrites shard `name` with each named tensor replaced by fn(the old array), or dropped for None."""
    def corrupt(folder):
        path = os.path.join(folder, name)
        t, meta = ds.read_safetensors(path)
        t = dict(t)
        for k, fn in changes.items():
            if fn is None:
                del t[k]
            else:
                t[k] = np.ascontiguousarray(fn(t[k]))
        ds.write_safetensors_np(path, t, meta)
    return corrupt


def truncate(name, size):
    """Cuts shard `name` to size bytes (negative: that many bytes shorter)."""
    def corrupt(folder):
        path = os.path.join(folder, name)
        with open(path, "r+b") as f:
            f.truncate(size if size >= 0 else os.path.getsize(path) + size)
    return corrupt


def header(name, change):
    """Rewrites shard `name`'s JSON header after change(header dict), leaving the data bytes as they were."""
    def corrupt(folder):
        path = os.path.join(folder, name)
        with open(path, "rb") as f:
            raw = f.read()
        n = int.from_bytes(raw[:8], "little")
        h = json.loads(raw[8:8 + n])
        change(h)
        text = json.dumps(h).encode()
        with open(path, "wb") as f:
            f.write(len(text).to_bytes(8, "little") + text + raw[8 + n:])
    return corrupt


def overwrite(name, offset, data):
    def corrupt(folder):
        with open(os.path.join(folder, name), "r+b") as f:
            f.seek(offset)
            f.write(data)
    return corrupt


def remove(name):
    return lambda folder: os.remove(os.path.join(folder, name))


def second_track_shard(folder):
    """Adds a second track shard whose tracks have 200 points (the first has 400); the manifest states no points,
    so the first shard's P is the one to agree with."""
    shutil.copy(os.path.join(folder, TRACKS), os.path.join(folder, "tracks_001.safetensors"))
    tensors("tracks_001.safetensors", tracks=lambda a: a[:, :200], visible=lambda a: a[:, :200])(folder)

    def list_it(m):
        del m["points"]
        m["tracks"].append({"file": "tracks_001.safetensors", "samples": 64})
    manifest(list_it)(folder)


T, D = ds.load_tracks, ds.load_demos
# (what, loader, corruption, strings the message must hold)
CASES = [
    ("shard missing", T, remove(TRACKS), [TRACKS, "missing"]),
    ("shard truncated", T, truncate(TRACKS, -1000), [TRACKS, "'visible'", "truncated"]),
    ("header longer than the file", T, truncate(TRACKS, 100), [TRACKS, "header length"]),
    ("shard of 5 bytes", D, truncate(DEMOS, 5), [DEMOS, "too short"]),
    ("offsets past the data", T,
     header(TRACKS, lambda h: h["visible"].update(data_offsets=[10 ** 9, 10 ** 9 + 64 * 400 * 8])),
     [TRACKS, "'visible'"]),
    ("offsets disagree with the shape", T, header(TRACKS, lambda h: h["goal"].update(shape=[64, 128, 128, 4])),
     [TRACKS, "'goal'"]),
    ("header not JSON", T, overwrite(TRACKS, 8, b"{{"), [TRACKS, "JSON"]),
    ("tensor dropped", T, tensors(TRACKS, goal=None), [TRACKS, "'goal'"]),
    ("tracks count disagrees with initial", T, tensors(TRACKS, tracks=lambda a: a[:63]),
     [TRACKS, "'tracks'", "N = 64"]),
    ("tracks horizon not the manifest's", T,
     tensors(TRACKS, tracks=lambda a: a[:, :, :4], visible=lambda a: a[:, :, :4]),
     [TRACKS, "'tracks'", "H = 8", "horizon"]),
    ("tracks without the coordinate axis", T, tensors(TRACKS, tracks=lambda a: a[..., 0]), [TRACKS, "'tracks'"]),
    ("visible of other points than tracks", T, tensors(TRACKS, visible=lambda a: a[:, :399]), [TRACKS, "'visible'"]),
    ("images of 64 pixels", T, tensors(TRACKS, initial=lambda a: a[:, ::2, ::2]), [TRACKS, "'initial'"]),
    ("tracks in float64", T, tensors(TRACKS, tracks=lambda a: a.astype(np.float64)), [TRACKS, "'tracks'", "float64"]),
    ("shards disagree on P", T, second_track_shard, ["tracks_001.safetensors", "'tracks'", "P = 400", TRACKS]),
    ("manifest samples disagree", T, entry("tracks", samples=63), [TRACKS, "63", "64", "manifest.json"]),
    ("manifest episodes disagree", D, entry("demos", episodes=9), [DEMOS, "9", "8", "manifest.json"]),
    ("manifest entry without a count", D, entry("demos", episodes=None), ["manifest.json", "demos[0]"]),
    ("manifest not JSON", T, overwrite("manifest.json", 0, b"{{"), ["manifest.json", "JSON"]),
    ("manifest without the tracks list", T, drop("tracks"), ["manifest.json", "'tracks'"]),
    ("manifest of another format", D, manifest(lambda m: m.update(format="other")), ["manifest.json", "format"]),
    ("manifest without a version", D, drop("version"), ["manifest.json", "version"]),
    ("demo shard listed as a track shard", T, entry("tracks", file=DEMOS), [DEMOS, "format"]),
    ("plan of other steps than images", D, tensors(DEMOS, plan=lambda a: a[:, :11]), [DEMOS, "'plan'", "T = 12"]),
    ("episodes disagree across tensors", D, tensors(DEMOS, residual=lambda a: a[:7]), [DEMOS, "'residual'", "E = 8"]),
    ("length in int64", D, tensors(DEMOS, length=lambda a: a.astype(np.int64)), [DEMOS, "'length'", "int32"]),
    ("demo tensor dropped", D, tensors(DEMOS, action=None), [DEMOS, "'action'"]),
]


def run_case(base, work, what, loader, corrupt, needles):
    folder = os.path.join(work, "case")
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(base, folder)
    corrupt(folder)
    try:
        loader(folder)
    except ds.DatasetError as e:
        msg = str(e)
        missing = [s for s in needles if s not in msg]
        if missing or "\n" in msg:
            return f"{what}: the message {msg!r} lacks {missing} (or is not one line)"
        print(f"ok  {what}: {msg}")
        return None
    return f"{what}: accepted"


def cli_check(base, work, script, prog, shard):
    """The training script, given a copy of the dataset with `shard` truncated, exits 2 with one line 'prog: ...'
    on stderr that names the shard."""
    bad = os.path.join(work, prog)
    shutil.copytree(base, bad)
    truncate(shard, -1000)(bad)
    r = subprocess.run([sys.executable, os.path.join(ROOT, "tools", script), "--data", bad, "--threads", "1",
                        "--max-steps", "1", "--out", os.path.join(work, "never.safetensors")],
                       capture_output=True, text=True, timeout=300)
    lines = r.stderr.strip().splitlines()
    if r.returncode != 2 or len(lines) != 1 or not lines[0].startswith(prog + ": ") or shard not in lines[0]:
        return f"{script}: exit {r.returncode}, stderr {r.stderr!r} (expected 2 and one line '{prog}: ...')"
    print(f"ok  {script} exits 2: {lines[0]}")
    return None


def residual_sets_check(base, work):
    """train_residual.py refuses demo folders that disagree on T, and --init weights of another network, with one
    line that names them (exit 2)."""
    other = ds.make_synthetic(os.path.join(work, "other_T"), T=9)
    checks = [(["--data", base, other], ["(T, P, H)", "other_T", "(9,"]),
              (["--data", base, "--init", os.path.join(ROOT, "tests", "data", "models", "track_untrained.safetensors")],
               ["track_untrained.safetensors", "does not fit this policy"])]
    for args, needles in checks:
        r = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "train_residual.py"), *args, "--threads", "1",
                            "--max-steps", "1", "--out", os.path.join(work, "never.safetensors")],
                           capture_output=True, text=True, timeout=300)
        lines = r.stderr.strip().splitlines()
        if r.returncode != 2 or len(lines) != 1 or any(n not in lines[0] for n in needles):
            return f"train_residual.py {args[-1]}: exit {r.returncode}, stderr {r.stderr!r} (expected 2, {needles})"
        print(f"ok  train_residual.py exits 2: {lines[0]}")
    return end_residual_check(base, work)


def end_residual_check(base, work):
    """--max-end-residual-cm leaves out the episodes whose plan ends farther than that from the demonstrator's (the
    median residual translation over the last 5 valid steps, computed here on its own), and refuses a threshold that
    leaves nothing to train on."""
    data = ds.load_demos(base)
    ends = []
    for e, n in enumerate(data["length"]):
        tail = data["residual"][e, max(0, int(n) - 5):int(n), :3]
        ends.append(100.0 * float(np.median(np.sqrt((tail.astype(np.float64) ** 2).sum(1)))))
    ends = np.array(ends)
    threshold = float(np.median(ends))
    expected = int((ends > threshold).sum())
    if expected == 0:
        return f"end_residual_check: the synthetic episodes' plan ends do not differ ({ends})"
    script = os.path.join(ROOT, "tools", "train_residual.py")
    out = os.path.join(work, "filtered.safetensors")
    r = subprocess.run([sys.executable, script, "--data", base, "--threads", "1", "--max-steps", "1", "--holdout", "0",
                        "--max-end-residual-cm", repr(threshold), "--out", out], capture_output=True, text=True,
                       timeout=300)
    if r.returncode != 0:
        return f"train_residual.py --max-end-residual-cm {threshold}: exit {r.returncode}, stderr {r.stderr!r}"
    with open(os.path.splitext(out)[0] + ".json") as f:
        metrics = json.load(f)
    kept = metrics["train_episodes"]
    if metrics["left_out_episodes"] != expected or kept != len(ends) - expected:
        return (f"train_residual.py --max-end-residual-cm {threshold}: left out {metrics['left_out_episodes']}, "
                f"trained on {kept} of {len(ends)} (expected {expected} left out)")
    print(f"ok  --max-end-residual-cm {threshold:.3f} leaves out {expected} of {len(ends)} episodes")
    r = subprocess.run([sys.executable, script, "--data", base, "--threads", "1", "--max-steps", "1",
                        "--max-end-residual-cm", "1e-9", "--out", out], capture_output=True, text=True, timeout=300)
    lines = r.stderr.strip().splitlines()
    if r.returncode != 2 or len(lines) != 1 or "leaves no training episode" not in lines[0]:
        return f"train_residual.py --max-end-residual-cm 1e-9: exit {r.returncode}, stderr {r.stderr!r} (expected 2)"
    print(f"ok  train_residual.py exits 2: {lines[0]}")
    return None


def has_torch():
    return subprocess.run([sys.executable, "-c", "import torch"], capture_output=True).returncode == 0


def main():
    work = tempfile.mkdtemp(prefix="t2a_dataset_validation_")
    try:
        base = ds.make_synthetic(os.path.join(work, "good"))
        ds.load_tracks(base)
        ds.load_demos(base)
        results = [run_case(base, work, *case) for case in CASES]
        if has_torch():
            results += [cli_check(base, work, "train_tracks.py", "train_tracks", TRACKS),
                        cli_check(base, work, "train_residual.py", "train_residual", DEMOS),
                        residual_sets_check(base, work)]
        else:
            print("skipped the training scripts' exit codes: no torch")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    failures = [r for r in results if r]
    for f in failures:
        print("FAIL " + f)
    print(f"{len(results)} checks, {len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
