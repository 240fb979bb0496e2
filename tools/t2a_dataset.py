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

  /usr/bin/python3 tools/t2a_dataset.py --synthetic /tmp/t2a_synth   # writes a small synthetic dataset
  /usr/bin/python3 tools/t2a_dataset.py --info DATASET               # prints what a dataset holds
"""

import argparse
import json
import os
import struct
import sys

import numpy as np

_NP = {"U8": np.uint8, "I8": np.int8, "I32": np.int32, "I64": np.int64, "F32": np.float32, "F64": np.float64,
       "F16": np.float16, "U16": np.uint16, "I16": np.int16, "BOOL": np.bool_}


class DatasetError(Exception):
    pass


def read_safetensors(path):
    """-> (dict name -> numpy array (owning its memory), metadata dict)."""
    with open(path, "rb") as f:
        raw = f.read()
    if len(raw) < 8:
        raise DatasetError(f"{path}: too short for a safetensors file")
    (n,) = struct.unpack("<Q", raw[:8])
    if 8 + n > len(raw):
        raise DatasetError(f"{path}: header length {n} exceeds the file size {len(raw)}")
    header = json.loads(raw[8:8 + n].decode("utf-8"))
    meta = header.pop("__metadata__", {}) or {}
    base = 8 + n
    out = {}
    for name, info in header.items():
        dt = _NP.get(info["dtype"])
        if dt is None:
            raise DatasetError(f"{path}: tensor '{name}' has unsupported dtype {info['dtype']}")
        a, b = info["data_offsets"]
        shape = tuple(int(d) for d in info["shape"])
        count = int(np.prod(shape)) if shape else 1
        if b - a != count * np.dtype(dt).itemsize or base + b > len(raw):
            raise DatasetError(f"{path}: tensor '{name}' has inconsistent offsets {a}..{b} for shape {shape}")
        out[name] = np.frombuffer(raw, dtype=dt, count=count, offset=base + a).reshape(shape)
    return out, meta


def write_safetensors_np(path, tensors, metadata=None):
    rev = {np.dtype(v): k for k, v in _NP.items()}
    header = {}
    if metadata:
        header["__metadata__"] = {str(k): str(v) for k, v in metadata.items()}
    blobs, off = [], 0
    for name, arr in tensors.items():
        arr = np.ascontiguousarray(arr)
        data = arr.tobytes()
        header[name] = {"dtype": rev[arr.dtype], "shape": list(arr.shape), "data_offsets": [off, off + len(data)]}
        blobs.append(data)
        off += len(data)
    text = json.dumps(header, separators=(",", ":")).encode("utf-8")
    text += b" " * ((8 - len(text) % 8) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for b in blobs:
            f.write(b)


def read_manifest(folder):
    path = os.path.join(folder, "manifest.json")
    if not os.path.isfile(path):
        raise DatasetError(f"{folder}: no manifest.json (not a track2act dataset folder)")
    with open(path) as f:
        m = json.load(f)
    if m.get("format") != "track2act.dataset":
        raise DatasetError(f"{path}: format is {m.get('format')!r}, expected 'track2act.dataset'")
    if int(m.get("version", 0)) != 1:
        raise DatasetError(f"{path}: version {m.get('version')!r}, this reader knows version 1")
    return m


def _check(name, arr, shape_tail, dtype, path):
    if arr is None:
        raise DatasetError(f"{path}: missing tensor '{name}'")
    if arr.dtype != dtype:
        raise DatasetError(f"{path}: tensor '{name}' is {arr.dtype}, expected {np.dtype(dtype)}")
    if tuple(arr.shape[1:len(shape_tail) + 1]) != tuple(shape_tail) and shape_tail:
        raise DatasetError(f"{path}: tensor '{name}' has shape {arr.shape}, expected (N, {shape_tail})")


def load_tracks(folder):
    """Concatenated track shards: dict initial (N,128,128,3) u8, goal u8, tracks (N,P,H,2) f32, visible (N,P,H) u8."""
    m = read_manifest(folder)
    parts = {"initial": [], "goal": [], "tracks": [], "visible": []}
    for entry in m.get("tracks", []):
        path = os.path.join(folder, entry["file"])
        t, _ = read_safetensors(path)
        _check("initial", t.get("initial"), (128, 128, 3), np.uint8, path)
        _check("goal", t.get("goal"), (128, 128, 3), np.uint8, path)
        _check("tracks", t.get("tracks"), (), np.float32, path)
        n = t["initial"].shape[0]
        if t["tracks"].ndim != 4 or t["tracks"].shape[0] != n or t["tracks"].shape[3] != 2:
            raise DatasetError(f"{path}: tracks has shape {t['tracks'].shape}, expected ({n}, P, H, 2)")
        for k in parts:
            if k == "visible" and "visible" not in t:
                parts[k].append(np.ones(t["tracks"].shape[:3], np.uint8))
            else:
                parts[k].append(t[k])
    if not parts["initial"]:
        raise DatasetError(f"{folder}: the manifest lists no track shards")
    return {k: np.concatenate(v, axis=0) for k, v in parts.items()}


DEMO_KEYS = ("images", "goal", "tracks", "plan", "action", "residual", "length")


def load_demos(folder):
    """Concatenated demo shards (all episodes padded to the same T within a shard; shards must agree on T)."""
    m = read_manifest(folder)
    parts = {k: [] for k in DEMO_KEYS}
    for entry in m.get("demos", []):
        path = os.path.join(folder, entry["file"])
        t, _ = read_safetensors(path)
        for k in DEMO_KEYS:
            if k not in t:
                raise DatasetError(f"{path}: missing tensor '{k}'")
        _check("images", t["images"], (), np.uint8, path)
        e, T = t["images"].shape[:2]
        if t["images"].shape[2:] != (128, 128, 3):
            raise DatasetError(f"{path}: images has shape {t['images'].shape}, expected (E, T, 128, 128, 3)")
        for k, tail in (("plan", (T, 10)), ("action", (T, 7)), ("residual", (T, 7))):
            if t[k].shape != (e,) + tail:
                raise DatasetError(f"{path}: {k} has shape {t[k].shape}, expected {(e,) + tail}")
        if parts["images"] and parts["images"][0].shape[1] != T:
            raise DatasetError(f"{path}: T = {T} differs from an earlier shard's {parts['images'][0].shape[1]}")
        for k in DEMO_KEYS:
            parts[k].append(t[k])
    if not parts["images"]:
        raise DatasetError(f"{folder}: the manifest lists no demo shards")
    out = {k: np.concatenate(v, axis=0) for k, v in parts.items()}
    out["length"] = np.clip(out["length"].astype(np.int64), 1, out["images"].shape[1])
    return out


# ---------------------------------------------------------------------------------------------------------------
# Synthetic data: a coloured square on a textured background moves (and the tracks on it move with it).


def default_grid_128(g=20):
    """The reference's default 20x20 query grid (DESIGN.md §3), in 128x128 model pixels, index j*g + i."""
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
                          "visible": np.ones((n_tracks, 400, H), np.uint8)})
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
                          "length": np.array(lens, np.int32)})
    manifest = {"format": "track2act.dataset", "version": 1, "synthetic": True,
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
