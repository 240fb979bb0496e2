#!/usr/bin/python3
"""Reader of the track2act training dataset (the folder `t2a-make-dataset` writes), shared by tools/train_tracks.py
and tools/train_residual.py; also a tiny synthetic generator of the same format for self-tests.

Format: a folder with manifest.json
  {"format": "track2act.dataset", "version": 1, "tracks": [{"file", "samples"}...], "demos": [{"file", "episodes"}...]}
and safetensors shards (8-byte little-endian header length, JSON header, data):
  track shard: initial U8 (N,128,128,3), goal U8 (N,128,128,3), tracks F32 (N,400,8,2) in pixels of the 128x128
               images, visible U8 (N,400,8)
  demo shard:  images U8 (E,T,128,128,3), goal U8 (E,128,128,3), tracks F32 (E,400,8,2) (128-px pixels),
               plan F32 (E,T,10) plan tokens, action F32 (E,T,7), residual F32 (E,T,7), length I32 (E,)
Shards are read whole into memory (numpy, images stay uint8) and concatenated; no extra packages.
A dataset that disagrees with itself is refused with a DatasetError naming the file (and the tensor): a manifest
that is not JSON or lacks format / version / the shard list, a listed shard that is missing or truncated, tensors
missing or of the wrong dtype, shapes whose sizes disagree (the count N or E across a shard's tensors and with the
manifest entry's samples / episodes; P, H, T across shards and with the manifest's points / horizon / demo_steps).

  /usr/bin/python3 tools/t2a_dataset.py --synthetic /tmp/t2a_synth   # writes a small synthetic dataset
  /usr/bin/python3 tools/t2a_dataset.py --info DATASET               # prints what a dataset holds
"""

import argparse
import json
import os
import sys

import numpy as np

import t2a_safetensors  # tools/, beside this file

_NP = {"U8": np.uint8, "I8": np.int8, "I32": np.int32, "I64": np.int64, "F32": np.float32, "F64": np.float64,
       "F16": np.float16, "U16": np.uint16, "I16": np.int16, "BOOL": np.bool_}


class DatasetError(Exception):
    pass


def read_safetensors(path):
    """-> (dict name -> numpy array (read-only, over the file's bytes), metadata dict). A file that is short, whose
    header is not a safetensors header, or whose tensors lie outside its data is refused, naming the file."""
    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        raise DatasetError(f"{path}: cannot read: {e.strerror}") from None
    header, base = t2a_safetensors.parse_header(raw, path, DatasetError)
    meta = header.pop("__metadata__", {}) or {}
    return {name: _tensor(path, name, info, raw, base) for name, info in header.items()}, meta


def _tensor(path, name, info, raw, base):
    """One header entry -> the array it describes in raw, whose data section starts at byte `base`."""
    try:
        dt = _NP.get(info["dtype"])
        shape = tuple(int(d) for d in info["shape"])
        a, b = (int(o) for o in info["data_offsets"])
    except (KeyError, TypeError, ValueError):
        raise DatasetError(f"{path}: tensor '{name}' has a malformed header entry {info!r}") from None
    if dt is None:
        raise DatasetError(f"{path}: tensor '{name}' has unsupported dtype {info['dtype']}")
    if any(d < 0 for d in shape):
        raise DatasetError(f"{path}: tensor '{name}' has a negative dimension in shape {shape}")
    count = int(np.prod(shape)) if shape else 1
    if not 0 <= a <= b or b - a != count * np.dtype(dt).itemsize:
        raise DatasetError(f"{path}: tensor '{name}' has inconsistent offsets {a}..{b} for shape {shape} "
                           f"{info['dtype']}")
    if base + b > len(raw):
        raise DatasetError(f"{path}: tensor '{name}' ends at data byte {b}, past the file's {len(raw) - base} "
                           f"data bytes (truncated?)")
    return np.frombuffer(raw, dtype=dt, count=count, offset=base + a).reshape(shape)


def write_safetensors_np(path, tensors, metadata=None):
    """name -> NumPy array, in order; metadata: str -> str (t2a_safetensors.write)."""
    rev = {np.dtype(v): k for k, v in _NP.items()}
    entries = []
    for name, arr in tensors.items():
        arr = np.ascontiguousarray(arr)
        entries.append((name, rev[arr.dtype], arr.shape, arr.tobytes()))
    t2a_safetensors.write(path, entries, metadata)


def read_manifest(folder):
    path = os.path.join(folder, "manifest.json")
    if not os.path.isfile(path):
        raise DatasetError(f"{folder}: no manifest.json (not a track2act dataset folder)")
    try:
        with open(path, "rb") as f:
            m = json.loads(f.read().decode("utf-8"))
    except OSError as e:
        raise DatasetError(f"{path}: cannot read: {e.strerror}") from None
    except ValueError as e:
        raise DatasetError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(m, dict):
        raise DatasetError(f"{path}: not a JSON object")
    if m.get("format") != "track2act.dataset":
        raise DatasetError(f"{path}: format is {m.get('format')!r}, expected 'track2act.dataset'")
    if m.get("version") != 1:
        raise DatasetError(f"{path}: version {m.get('version')!r}, this reader knows version 1")
    return m


def generator_command(folder):
    """How `folder` was made, as a shipped model's metadata names its data: the t2a-make-dataset command of its
    manifest without the program's path and without --out (a folder of the machine that made it), e.g.
    "t2a-make-dataset --track-samples 4000 --demo-episodes 0 --seed 1". A folder without a recorded command is
    named by its last path component."""
    try:
        command = read_manifest(folder).get("command", "")
    except DatasetError:
        command = ""
    words = command.split() if isinstance(command, str) else []
    if not words:
        return os.path.basename(os.path.normpath(folder))
    out = [os.path.basename(words[0])]
    skip = False
    for w in words[1:]:
        if skip:
            skip = False
        elif w == "--out":
            skip = True
        else:
            out.append(w)
    return " ".join(out)


def _count(value):
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _shard_entries(folder, m, key, count_key):
    """The manifest's list `key` -> [(shard path, count)]; each entry must name an existing file and a count."""
    where = os.path.join(folder, "manifest.json")
    entries = m.get(key)
    if not isinstance(entries, list):
        raise DatasetError(f"{where}: no '{key}' list")
    if not entries:
        raise DatasetError(f"{where}: lists no shards under '{key}'")
    out = []
    for i, e in enumerate(entries):
        if not (isinstance(e, dict) and isinstance(e.get("file"), str) and e["file"] and _count(e.get(count_key))):
            raise DatasetError(f"{where}: {key}[{i}] is {e!r}, expected {{\"file\": NAME, \"{count_key}\": COUNT}}")
        path = os.path.join(folder, e["file"])
        if not os.path.isfile(path):
            raise DatasetError(f"{path}: missing (listed in {where})")
        out.append((path, e[count_key]))
    return out


def _dims_text(dims):
    return "(" + ", ".join(str(d) for d in dims) + ")"


def check_tensors(path, tensors, spec, known, optional=()):
    """Checks a shard's tensors against spec {name: (dtype, dims)}, dims being ints or size names ("N", "P", ...)
    that must agree across the tensors. `known` {size name: (size, where it was stated)} holds sizes fixed
    before this shard (by the manifest or an earlier shard). -> {size name: size} of this shard."""
    sizes = {k: v for k, (v, _) in known.items()}
    source = {k: s for k, (_, s) in known.items()}
    for name, (dtype, dims) in spec.items():
        arr = tensors.get(name)
        if arr is None:
            if name in optional:
                continue
            raise DatasetError(f"{path}: missing tensor '{name}'")
        if arr.dtype != dtype:
            raise DatasetError(f"{path}: tensor '{name}' is {arr.dtype}, expected {np.dtype(dtype)}")
        if arr.ndim != len(dims):
            raise DatasetError(f"{path}: tensor '{name}' has shape {arr.shape}, expected {_dims_text(dims)}")
        for d, size in zip(dims, arr.shape):
            if isinstance(d, str) and d not in sizes:
                sizes[d], source[d] = size, f"tensor '{name}'"
            expected = sizes[d] if isinstance(d, str) else d
            if size != expected:
                why = f" with {d} = {expected} as in {source[d]}" if isinstance(d, str) else ""
                raise DatasetError(f"{path}: tensor '{name}' has shape {arr.shape}, expected {_dims_text(dims)}{why}")
    return sizes


def _load_shards(folder, key, count_key, spec, stated, shard_format, optional=()):
    """Reads and checks the shards the manifest lists under `key` -> {tensor name: [array or None, per shard]}.
    The first dimension must be the entry's count_key; the other sizes must agree with the manifest's keys named
    in `stated` {manifest key: size name} and across the shards (they are concatenated)."""
    m = read_manifest(folder)
    where = os.path.join(folder, "manifest.json")
    known = {d: (m[k], f"{where} '{k}'") for k, d in stated.items() if _count(m.get(k))}
    count_dim = next(iter(spec.values()))[1][0]
    parts = {k: [] for k in spec}
    for path, count in _shard_entries(folder, m, key, count_key):
        tensors, meta = read_safetensors(path)
        if meta.get("format", shard_format) != shard_format:
            raise DatasetError(f"{path}: shard format {meta['format']!r}, expected {shard_format!r}")
        sizes = check_tensors(path, tensors, spec, known, optional)
        if sizes[count_dim] != count:
            raise DatasetError(f"{path}: holds {sizes[count_dim]} {count_key}, {where} says {count}")
        for d, size in sizes.items():
            if d != count_dim and d not in known:
                known[d] = (size, path)
        for k in spec:
            parts[k].append(tensors.get(k))
    return parts


U8, I32, F32 = np.uint8, np.int32, np.float32
TRACK_SPEC = {"initial": (U8, ("N", 128, 128, 3)), "goal": (U8, ("N", 128, 128, 3)),
              "tracks": (F32, ("N", "P", "H", 2)), "visible": (U8, ("N", "P", "H"))}
DEMO_SPEC = {"images": (U8, ("E", "T", 128, 128, 3)), "goal": (U8, ("E", 128, 128, 3)),
             "tracks": (F32, ("E", "P", "H", 2)), "plan": (F32, ("E", "T", 10)), "action": (F32, ("E", "T", 7)),
             "residual": (F32, ("E", "T", 7)), "length": (I32, ("E",))}


def load_tracks(folder):
    """Concatenated track shards: dict initial (N,128,128,3) u8, goal u8, tracks (N,P,H,2) f32, visible (N,P,H) u8
    (all ones where a shard has no 'visible')."""
    parts = _load_shards(folder, "tracks", "samples", TRACK_SPEC, {"points": "P", "horizon": "H"},
                         "track2act.dataset.tracks", optional=("visible",))
    parts["visible"] = [np.ones(t.shape[:3], np.uint8) if v is None else v
                        for v, t in zip(parts["visible"], parts["tracks"])]
    return {k: np.concatenate(v, axis=0) for k, v in parts.items()}


def load_demos(folder):
    """Concatenated demo shards (all episodes padded to the same T within a shard; shards must agree on T)."""
    parts = _load_shards(folder, "demos", "episodes", DEMO_SPEC,
                         {"points": "P", "horizon": "H", "demo_steps": "T"}, "track2act.dataset.demos")
    out = {k: np.concatenate(v, axis=0) for k, v in parts.items()}
    out["length"] = np.clip(out["length"].astype(np.int64), 1, out["images"].shape[1])
    return out


# ---------------------------------------------------------------------------------------------------------------
# Synthetic data: a coloured square on a textured background moves (and the tracks on it move with it).


def default_grid_128(g=20):
    """The reference's default 20x20 query grid (docs/design.md §3), in 128x128 model pixels, index j*g + i."""
    s = 512 / 64
    xs = s + np.arange(g) / (g - 1) * (512 - 2 * s)
    ys = s + np.arange(g) / (g - 1) * (384 - 2 * s)
    X, Y = np.meshgrid(xs * 128 / 512, ys * 128 / 384)
    return np.stack([X.reshape(-1), Y.reshape(-1)], axis=1).astype(np.float32)


def _render(rng_bg, centre, half, colour):
    img = rng_bg.copy()
    x0, y0 = int(round(centre[0] - half)), int(round(centre[1] - half))
    x1, y1 = int(round(centre[0] + half)), int(round(centre[1] + half))
    img[max(y0, 0):max(y1, 0), max(x0, 0):max(x1, 0)] = colour
    return img


def _synthetic_episode(rng, H, T):
    bg = (rng.integers(60, 120, size=(1, 1, 3)) + rng.integers(0, 20, size=(128, 128, 3))).astype(np.uint8)
    half = float(rng.uniform(12, 20))
    start = rng.uniform(30, 98, size=2)
    motion = rng.uniform(-25, 25, size=2)
    colour = rng.integers(150, 255, size=3).astype(np.uint8)
    grid = default_grid_128()
    inside = np.all(np.abs(grid - start[None]) <= half, axis=1)
    frac = np.arange(H) / (H - 1)
    tracks = np.repeat(grid[:, None, :], H, axis=1).copy()
    tracks[inside] += frac[None, :, None] * motion[None, None, :]
    frames = [_render(bg, start + motion * min(k / max(T - 1, 1), 1.0), half, colour) for k in range(T)]
    return frames, _render(bg, start + motion, half, colour), tracks.astype(np.float32), motion


def make_synthetic(folder, n_tracks=64, n_episodes=8, T=12, seed=0, H=8):
    """Writes a small dataset in the t2a-make-dataset format (one track shard, one demo shard)."""
    rng = np.random.default_rng(seed)
    os.makedirs(folder, exist_ok=True)
    init, goal, tr = [], [], []
    for _ in range(n_tracks):
        frames, g, tracks, _ = _synthetic_episode(rng, H, 2)
        init.append(frames[0])
        goal.append(g)
        tr.append(tracks)
    write_safetensors_np(os.path.join(folder, "tracks_000.safetensors"),
                         {"initial": np.stack(init), "goal": np.stack(goal), "tracks": np.stack(tr),
                          "visible": np.ones((n_tracks, 400, H), np.uint8)},
                         {"format": "track2act.dataset.tracks", "version": 1})
    imgs, goals, trs, plans, acts, ress, lens = [], [], [], [], [], [], []
    for _ in range(n_episodes):
        frames, g, tracks, motion = _synthetic_episode(rng, H, T)
        length = int(rng.integers(T // 2, T + 1))
        plan = np.zeros((T, 10), np.float32)
        s = np.minimum(np.arange(T) / max(T - 1, 1), 1.0)
        plan[:, 0] = 0.4 + 0.002 * motion[0] * s
        plan[:, 1] = 0.002 * motion[1] * s
        plan[:, 2] = 0.1
        plan[:, 3] = 1.0  # identity rotation: columns (1,0,0), (0,1,0)
        plan[:, 7] = 1.0
        plan[:, 9] = 1.0
        res = (rng.normal(size=(T, 7)) * np.array([0.01, 0.01, 0.01, 0.02, 0.02, 0.02, 0.0])).astype(np.float32)
        res[:, 0] += 0.005 * np.sign(motion[0])
        act = np.concatenate([plan[:, :3] + res[:, :3], res[:, 3:6], plan[:, 9:10] + res[:, 6:7]], axis=1)
        imgs.append(np.stack(frames))
        goals.append(g)
        trs.append(tracks)
        plans.append(plan)
        acts.append(act.astype(np.float32))
        ress.append(res)
        lens.append(length)
    write_safetensors_np(os.path.join(folder, "demos_000.safetensors"),
                         {"images": np.stack(imgs), "goal": np.stack(goals), "tracks": np.stack(trs),
                          "plan": np.stack(plans), "action": np.stack(acts), "residual": np.stack(ress),
                          "length": np.array(lens, np.int32)},
                         {"format": "track2act.dataset.demos", "version": 1})
    manifest = {"format": "track2act.dataset", "version": 1, "synthetic": True, "points": 400, "horizon": H,
                "demo_steps": T,
                "tracks": [{"file": "tracks_000.safetensors", "samples": n_tracks}],
                "demos": [{"file": "demos_000.safetensors", "episodes": n_episodes}]}
    with open(os.path.join(folder, "manifest.json"), "w") as f:
        json.dump(manifest, f, indent=1)
    return folder


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--synthetic", metavar="DIR", help="write a small synthetic dataset to DIR")
    p.add_argument("--info", metavar="DIR", help="print the contents of a dataset")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    if args.synthetic:
        make_synthetic(args.synthetic, seed=args.seed)
        print(f"wrote {args.synthetic}")
    if args.info or args.synthetic:
        d = args.info or args.synthetic
        try:
            for name, loader in (("tracks", load_tracks), ("demos", load_demos)):
                try:
                    data = loader(d)
                    print(name + ": " + ", ".join(f"{k} {v.dtype} {tuple(v.shape)}" for k, v in data.items()))
                except DatasetError as e:
                    print(f"{name}: {e}")
        except DatasetError as e:
            print(e, file=sys.stderr)
            return 2
    if not (args.synthetic or args.info):
        p.print_help()
    return 0


if __name__ == "__main__":
    sys.exit(main())
