#!/usr/bin/python3
r"""Behaviour cloning of the Track2Act residual policy (docs/design.md §4; t2a_reference_policy.ResidualPolicyRef) on the
demos of a t2a-make-dataset folder; writes safetensors that the C++ policy::ResidualPolicy loads (t2a-run
--policy-weights, --mode residual|actions).

Reproduce (the defaults: ~35 minutes on 2 CPU cores, Debian python3-torch):

  /usr/bin/python3 tools/train_residual.py --data DATASET --out policy_small.safetensors \
      --metrics policy_metrics.json --minutes 35 --threads 1

Measured speed of the defaults (batch 16, 200 points, 2-core VM shared with compiler jobs, load ~4): ~25 samples/s
at --threads 1, 7-11 samples/s at --threads 2 (contention); not measured on an idle machine.

Self-test on a tiny synthetic dataset (same format, written to /tmp):

  /usr/bin/python3 tools/train_residual.py --synthetic /tmp/t2a_synth --out /tmp/policy.safetensors --minutes 1 \
      --threads 1

Several demo folders train together (--data A B: they must agree on T, P, H), and --init continues from a file
this script wrote (same sizes and mode), e.g. the shipped policy on new demonstrations:

  /usr/bin/python3 tools/train_residual.py --data data/demos7 data/demos_pred --init models/residual_small_mw.safetensors \
      --out policy.safetensors --minutes 30 --threads 1

On a GPU (--device cuda) and data-parallel under torchrun as tools/train_tracks.py (its docstring has the
details: --batch per rank, rank 0 writes the outputs and evaluates, metadata train_ranks):

  /usr/bin/python3 tools/train_residual.py --data DATASET --out policy.safetensors --device cuda --minutes 35
  torchrun --standalone --nproc_per_node 4 tools/train_residual.py --data DATASET --out policy.safetensors \
      --device cuda --minutes 35

Model: ResidualPolicyRef, default hidden 128, depth 4, 4 heads, H = 8 track steps, h = 4 plan tokens, ResNet18GN
encoder of width 16 (embedding 128), shared for I_t and G; fresh DiT-style initialisation (zero outputs: the untrained
policy returns 0). --point-features layer2,layer3 adds the point-feature extension (docs/design.md §10): the current
and goal images' encoder maps at those stages, sampled at each track's planned end, projected onto its token; with
--init from a policy without them the projection starts at zero, so training starts from that policy exactly.

One training example = a demo episode e and a control step t, uniform over 0..length_e - 1:
  tracks  the episode's tracks (128-px pixels) normalised 2 (u - lo) / (hi - lo) - 1, (lo, hi) = (0, 96), model layout
          (2H, P) channel 2t + k; a random subset of --points points per example (P is free for the network; the
          C++ side gives all of them)
  plan    plan tokens t..t+h-1 (indices past length - 1 repeat the last valid step), as the executor pads
  step    t (float), images I_t (current frame) and G (goal), float 0..255 planar (N, 3, 128, 128)
  target  `residual` (default, --mode residual) or `action` (--mode actions) for steps t..t+h-1; steps past length
          are masked out of the loss.
Loss: weighted MSE over the 7 numbers of each valid step, after scaling translation to cm (x100), rotation to
rad x 10 and gripper x 1 (--weights changes these three scales). The loop shared with train_tracks.py
(t2a_training.train_loop: AdamW, gradient clipping 1.0, an EMA of the weights at --ema); the EMA weights are exported
with t2a_reference_policy.export_safetensors (metadata trained = "true", mode, training info). The metrics JSON holds the
final loss, steps, seconds, dataset size and, on held-out episodes, the per-part RMS error (translation cm, rotation
rad, gripper) of the EMA policy next to the all-zero prediction (the open-loop plan, for --mode residual).
--max-end-residual-cm X leaves out the episodes whose plan ends more than X cm from the demonstrator's (plans a
residual cannot carry, e.g. a predicted box motion in the wrong direction: learnt from, they teach the policy to
push every plan of that kind further); --eval-episodes caps the held-out evaluation.
The rotation error is of the rotation vectors (--rotation-loss vector; the default for residuals, which are small)
or chordal, ||exp(w_pred) - exp(w_target)||_F^2 / 2 (the default in actions mode, whose absolute orientations of
a gripper pointing down sit near |w| = pi, where the rotation vector flips). Held-out errors report the geodesic
angle.

The shipped policies' commands are in models/README.md, their measured figures in docs/results.md.
"""

import argparse
import json
import os
import sys
import time

_threads = "1"
for _i, _a in enumerate(sys.argv):
    if _a == "--threads" and _i + 1 < len(sys.argv):
        _threads = sys.argv[_i + 1]
    elif _a.startswith("--threads="):
        _threads = _a.split("=", 1)[1]
for _k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_k] = _threads
os.environ["OPENBLAS_NUM_THREADS"] = "1"  # torch uses its own (OpenMP) pool; OpenBLAS' pool would spin against it

import numpy as np  # noqa: E402
import torch  # noqa: E402
import torch.nn as nn  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import t2a_dataset as ds  # noqa: E402
import t2a_parallel as tp  # noqa: E402
import t2a_reference_model as ref  # noqa: E402
import t2a_reference_policy as pol  # noqa: E402
import t2a_training  # noqa: E402
from train_tracks import Encoding, images_to_model, split_indices  # noqa: E402


def make_batch(data, eps, steps, h, lo, hi, n_pts, rng, target_key, device):
    """Episode indices eps (B,), control steps (B,) -> model inputs and targets (torch, on device)."""
    B = len(eps)
    length = data["length"][eps]
    win = steps[:, None] + np.arange(h)[None, :]
    mask = win < length[:, None]
    win_c = np.minimum(win, (length - 1)[:, None])
    plan = torch.from_numpy(data["plan"][eps[:, None], win_c].astype(np.float32))
    target = torch.from_numpy(data[target_key][eps[:, None], win_c].astype(np.float32))
    tr = data["tracks"][eps]
    P = tr.shape[1]
    if n_pts < P:
        sel = np.argsort(rng.random((B, P)), axis=1)[:, :n_pts]
        tr = np.take_along_axis(tr, sel[:, :, None, None], axis=1)
    tracks = Encoding(lo, hi).encode(tr)  # absolute steps, as the C++ PolicyCorrector normalises them
    cur = images_to_model(data["images"][eps, steps])
    goal = images_to_model(data["goal"][eps])
    batch = tracks, plan, torch.from_numpy(steps.astype(np.float32)), cur, goal, target, torch.from_numpy(mask)
    return tuple(x.to(device) for x in batch)


def so3_exp(w):
    """Rotation vectors (..., 3) -> rotation matrices (..., 3, 3) (Rodrigues; exact to second order near 0)."""
    theta2 = (w * w).sum(-1, keepdim=True)
    theta = torch.sqrt(theta2.clamp(min=1e-12))
    small = theta2 < 1e-8
    a = torch.where(small, 1.0 - theta2 / 6.0, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24.0, (1.0 - torch.cos(theta)) / theta2.clamp(min=1e-12))
    x, y, z = w.unbind(-1)
    zero = torch.zeros_like(x)
    K = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(w.shape[:-1] + (3, 3))
    eye = torch.eye(3, dtype=w.dtype, device=w.device).expand(K.shape)
    return eye + a.unsqueeze(-1) * K + b.unsqueeze(-1) * (K @ K)


def weighted_se(pred, target, mask, scale, chordal_rotation):
    """Squared error of the scaled 7 numbers per valid step -> mean over valid steps and numbers. With
    chordal_rotation the rotation part is ||exp(w_pred) - exp(w_target)||_F^2 / 2 (for small errors about
    |w_pred - w_target|^2, its value for rotation vectors): a rotation vector near |w| = pi and its flipped twin are
    the same rotation and cost nothing, so absolute orientations of a gripper pointing down can be learned."""
    se = ((pred - target) * scale) ** 2
    if chordal_rotation:
        d = so3_exp(pred[..., 3:6]) - so3_exp(target[..., 3:6])
        rot = (d * d).sum((-2, -1)) / 2.0 * scale[3] ** 2
        se = torch.cat([se[..., :3], (rot / 3.0).unsqueeze(-1).expand(rot.shape + (3,)), se[..., 6:]], -1)
    m = mask.unsqueeze(-1).float()
    return (se * m).sum() / (m.sum() * pred.shape[-1]).clamp(min=1.0)


def rotation_angle(w_pred, w_target):
    """Geodesic angle (rad) between the rotations of two arrays of rotation vectors (N, 3) (numpy)."""
    with torch.no_grad():
        R = so3_exp(torch.from_numpy(w_pred).double()).transpose(-2, -1) @ so3_exp(torch.from_numpy(w_target).double())
        c = ((R.diagonal(dim1=-2, dim2=-1).sum(-1) - 1.0) / 2.0).clamp(-1.0, 1.0)
        return torch.arccos(c).numpy()


@torch.no_grad()
def evaluate(model, data, eps_idx, h, lo, hi, target_key, device, batch=16):
    """RMS errors over every valid (episode, step, k) of held-out episodes, full point set."""
    if len(eps_idx) == 0:
        return None
    model.eval()
    errs, zeros = [], []
    pairs = [(e, t) for e in eps_idx for t in range(int(data["length"][e]))]
    rng = np.random.default_rng(0)
    for s in range(0, len(pairs), batch):
        chunk = np.array(pairs[s:s + batch])
        tracks, plan, step, cur, goal, target, mask = make_batch(data, chunk[:, 0], chunk[:, 1], h, lo, hi, 10 ** 9,
                                                                 rng, target_key, device)
        pred = model.predict(tracks, plan, step, cur, goal)
        m = mask.cpu().numpy()
        errs.append(pred.cpu().numpy()[m])
        zeros.append(target.cpu().numpy()[m])
    model.train()
    p = np.concatenate(errs)
    t = np.concatenate(zeros)

    def parts(x, y):
        """RMS of x - y: translation (cm), the geodesic rotation angle (rad), gripper."""
        return {"translation_cm": float(100 * np.sqrt(np.mean(np.sum((x[:, :3] - y[:, :3]) ** 2, 1)))),
                "rotation_rad": float(np.sqrt(np.mean(rotation_angle(x[:, 3:6], y[:, 3:6]) ** 2))),
                "gripper": float(np.sqrt(np.mean((x[:, 6] - y[:, 6]) ** 2)))}

    return {"episodes": int(len(eps_idx)), "labels": int(len(p)), "rms_error": parts(p, t),
            "rms_zero_prediction": parts(np.zeros_like(t), t)}


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", nargs="+", help="dataset folders (manifest.json + shards), concatenated")
    p.add_argument("--init", metavar="WEIGHTS", help="start from a file this script wrote (same sizes and mode)")
    p.add_argument("--synthetic", metavar="DIR", help="write a tiny synthetic dataset to DIR and train on it")
    p.add_argument("--out", required=True, help="safetensors file to write (EMA weights, float32)")
    p.add_argument("--metrics", help="metrics JSON to write (default: OUT with .json)")
    p.add_argument("--mode", choices=pol.MODES, default="residual", help="label: residual (default) or actions")
    p.add_argument("--minutes", type=float, default=35.0, help="time budget; stops and exports when reached")
    p.add_argument("--max-steps", type=int, default=0, help="stop after this many optimiser steps (0: no limit)")
    p.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (also OMP_NUM_THREADS)")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=3e-4)
    p.add_argument("--ema", type=float, default=0.999)
    p.add_argument("--points", type=int, default=200, help="random tracks per example (0 or >= P: all)")
    p.add_argument("--hidden", type=int, default=128)
    p.add_argument("--depth", type=int, default=4)
    p.add_argument("--heads", type=int, default=4)
    p.add_argument("--plan-horizon", type=int, default=4)
    p.add_argument("--encoder-width", type=int, default=16)
    p.add_argument("--point-features", default="", metavar="STAGES",
                   help="encoder stages (e.g. layer2,layer3) sampled at each track's planned end in the current and "
                        "goal images and added to its token (metadata point_features); --init may lack them")
    p.add_argument("--coord-lo", type=float, default=0.0)
    p.add_argument("--coord-hi", type=float, default=96.0)
    p.add_argument("--weights", default="100,10,1",
                   help="loss scales of translation (m -> cm), rotation (rad), gripper (default 100,10,1)")
    p.add_argument("--rotation-loss", choices=("auto", "vector", "chordal"), default="auto",
                   help="rotation error: of the rotation vectors, or chordal between the rotations (auto: chordal in "
                        "actions mode, whose targets are absolute orientations near |w| = pi)")
    p.add_argument("--holdout", type=float, default=0.1, help="fraction of episodes held out for the evaluation")
    p.add_argument("--eval-episodes", type=int, default=0,
                   help="evaluate on at most this many held-out (and training) episodes (0: all held out)")
    p.add_argument("--max-end-residual-cm", type=float, default=0.0,
                   help="leave out episodes whose plan ends farther than this from the demonstrator's (the median "
                        "translation of the residual label over the last 5 steps; 0: keep every episode)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--log-every", type=int, default=20)
    tp.add_arguments(p)
    args = p.parse_args()

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)  # the model's initialisation: the same on every rank
    np.random.seed(args.seed)
    if not (args.data or args.synthetic):
        p.error("--data or --synthetic is required")
    w = [float(v) for v in args.weights.split(",")]
    if len(w) != 3:
        p.error("--weights needs three numbers")
    try:
        par = tp.Parallel(args.device, args.dist_backend)
    except ValueError as e:
        p.error(f"--device {args.device}: {e}")
    rc = run(args, par, w)
    par.close()
    return rc


def load_demo_sets(folders):
    """Several t2a-make-dataset demo folders concatenated; they must agree on T, P and H (named when not)."""
    parts = [ds.load_demos(f) for f in folders]
    shapes = {f: (d["images"].shape[1], *d["tracks"].shape[1:3]) for f, d in zip(folders, parts)}
    if len(set(shapes.values())) > 1:
        raise ds.DatasetError("demo datasets disagree on (T, P, H): " +
                              ", ".join(f"{f} {v}" for f, v in shapes.items()))
    return {k: np.concatenate([d[k] for d in parts], axis=0) for k in parts[0]}


def end_residual_cm(data):
    """Per episode: how far the plan ends from the demonstrator's path, the median translation (cm) of the residual
    label over its last 5 valid steps (the median ignores a perturbed step)."""
    out = np.empty(len(data["length"]))
    for e, n in enumerate(data["length"]):
        tail = data["residual"][e, max(0, int(n) - 5):int(n), :3]
        out[e] = 100.0 * np.median(np.linalg.norm(tail, axis=1))
    return out


def load_init(model, path, mode):
    """--init: the weights of a file this script wrote, with the same tensor names and shapes and mode. A policy with
    point features may start from one without them: its point_embedder keeps its zero initialisation, so it starts
    as that policy."""
    tensors, meta = ds.read_safetensors(path)
    if meta.get("mode", "residual") != mode:
        raise ds.DatasetError(f"{path}: trained for mode '{meta.get('mode')}', not '{mode}'")
    own = model.state_dict()
    missing = sorted(k for k in set(own) - set(tensors) if not k.startswith("point_embedder."))
    extra = sorted(set(tensors) - set(own))
    wrong = sorted(k for k in own if k in tensors and tuple(tensors[k].shape) != tuple(own[k].shape))
    if missing or extra or wrong:
        raise ds.DatasetError(f"{path}: does not fit this policy (missing {missing[:3]}, unknown {extra[:3]}, "
                              f"other shapes {wrong[:3]})")
    model.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in tensors.items()}, strict=False)


def run(args, par, w):
    if args.synthetic:
        if par.main:  # one writer; the other ranks read it after the barrier
            ds.make_synthetic(args.synthetic, seed=args.seed)
        par.barrier()
        args.data = [args.synthetic]
    try:
        data = load_demo_sets(args.data)
    except ds.DatasetError as e:
        if par.main:
            print(f"train_residual: {e}", file=sys.stderr)
        return 2
    target_key = "residual" if args.mode == "residual" else "action"
    E, T = data["images"].shape[:2]
    P, H = data["tracks"].shape[1:3]
    train_idx, held_idx = split_indices(E, args.holdout, args.seed)
    left_out = 0
    if args.max_end_residual_cm > 0:
        keep = end_residual_cm(data) <= args.max_end_residual_cm
        left_out = int((~keep).sum())
        train_idx, held_idx = train_idx[keep[train_idx]], held_idx[keep[held_idx]]
        par.log(f"--max-end-residual-cm {args.max_end_residual_cm:g}: {left_out} of {E} episodes left out")
        if len(train_idx) == 0:
            if par.main:
                print("train_residual: --max-end-residual-cm leaves no training episode", file=sys.stderr)
            return 2
    labels = int(data["length"][train_idx].sum())
    par.log(f"dataset {' + '.join(args.data)}: {E} episodes ({len(train_idx)} train, {len(held_idx)} held out), T = {T}, "
            f"{labels} training steps, P = {P}, H = {H}; target '{target_key}'")
    h = args.plan_horizon
    lo, hi = args.coord_lo, args.coord_hi
    chordal = args.rotation_loss == "chordal" or (args.rotation_loss == "auto" and args.mode == "actions")

    model = pol.ResidualPolicyRef(depth=args.depth, hidden=args.hidden, num_heads=args.heads, horizon=H, plan_horizon=h,
                                  mode=args.mode, coord_lo=lo, coord_hi=hi, encoder_width=args.encoder_width,
                                  point_features=ref.parse_point_features(args.point_features))
    if args.init:
        try:
            load_init(model, args.init, args.mode)
        except ds.DatasetError as e:
            if par.main:
                print(f"train_residual: --init: {e}", file=sys.stderr)
            return 2
        par.log(f"initialised from {args.init}")
    model.to(par.device)
    model.train()
    nparams = sum(q.numel() for q in model.parameters())
    n_pts = P if args.points <= 0 or args.points >= P else args.points
    ranks = f", {par.world} ranks (batch {args.batch} each)" if par.distributed else ""
    par.log(f"ResidualPolicy hidden {args.hidden}, depth {args.depth}, {args.heads} heads, H = {H}, h = {h}, encoder "
            f"width {args.encoder_width}: {nparams / 1e6:.2f} M parameters; batch {args.batch}, {n_pts} points, lr "
            f"{args.lr}, {args.threads} threads, device {par.device}{ranks}, budget {args.minutes} min")
    scale = torch.tensor([w[0]] * 3 + [w[1]] * 3 + [w[2]], dtype=torch.float32, device=par.device)
    # Each rank draws its own examples; rank 0 those of a single-process run.
    rng = np.random.default_rng(par.stream_seed(args.seed) + 2)

    def draw():
        """A random batch of (episode, control step, point subset) examples."""
        eps = rng.choice(train_idx, size=args.batch, replace=True)
        steps = (rng.random(args.batch) * data["length"][eps]).astype(np.int64)
        return make_batch(data, eps, steps, h, lo, hi, n_pts, rng, target_key, par.device)

    ema, step, seen, losses, seconds = train(args, par, PolicyLoss(model, scale, chordal), draw)
    if args.check_replicas and tp.check_replicas(par, "train_residual", model, ema):
        return 1
    if not par.main:
        return 0

    model.load_state_dict(ema.shadow)
    info = {"trained": "true", "source": "tools/train_residual.py", "encoder_width": args.encoder_width,
            "objective": f"behaviour cloning of '{target_key}', MSE with scales translation x{w[0]:g}, rotation "
                         f"x{w[1]:g} ({'chordal' if chordal else 'rotation vector'}), gripper x{w[2]:g}",
            "ema_decay": args.ema, "train_steps": step, "train_samples": seen, "train_seconds": f"{seconds:.0f}",
            "train_batch": args.batch, "train_points": n_pts, "train_lr": args.lr, "train_seed": args.seed,
            **({"train_ranks": par.world} if par.distributed else {}),
            "train_init": os.path.basename(args.init) if args.init else "",
            "dataset": "; ".join(ds.generator_command(d) for d in args.data), "dataset_episodes": E,
            # t2a-make-dataset's demonstrations are the simulated gripper's end-effector poses (its pinch site 6 cm
            # along its approach axis z): the frame in which the C++ executor feeds this policy (core/tool_frame.hpp).
            "tool_frame": "approach_along_z 0.06"}
    pol.export_safetensors(model, args.out, info)  # float32 on the CPU (write_safetensors moves them)
    print(f"wrote {args.out} (EMA weights, mode {args.mode}, {step} steps, {seen} samples, {seconds / 60:.1f} min)",
          flush=True)

    tail = losses[-max(1, min(len(losses), 50)):]
    metrics = {"script": "tools/train_residual.py", "out": os.path.abspath(args.out), "mode": args.mode,
               "steps": step, "samples_seen": seen, "seconds": seconds,
               "samples_per_second": seen / max(seconds, 1e-9), "final_loss": float(np.mean(tail)) if tail else None,
               "dataset": [ds.generator_command(d) for d in args.data], "dataset_episodes": int(E), "train_episodes": int(len(train_idx)),
               "held_out_episodes": int(len(held_idx)), "left_out_episodes": left_out, "train_labels": labels,
               "objective": info["objective"],
               "ranks": par.world, "config": vars(args)}
    t1 = time.time()
    n_eval = len(held_idx) if args.eval_episodes <= 0 else min(len(held_idx), args.eval_episodes)
    metrics["eval_held_out"] = evaluate(model, data, held_idx[:n_eval], h, lo, hi, target_key, par.device)
    metrics["eval_train_sample"] = evaluate(model, data, train_idx[:max(1, n_eval)], h, lo, hi, target_key,
                                            par.device)
    metrics["eval_seconds"] = time.time() - t1
    for k in ("eval_held_out", "eval_train_sample"):
        r = metrics[k]
        if r:
            print(f"{k}: {r['labels']} labels, RMS error {r['rms_error']} vs zero prediction {r['rms_zero_prediction']}",
                  flush=True)
    mpath = args.metrics or os.path.splitext(args.out)[0] + ".json"
    with open(mpath, "w") as f:
        json.dump(metrics, f, indent=1)
    print(f"wrote {mpath}", flush=True)
    return 0


class PolicyLoss(nn.Module):
    """One training forward: both images through the shared encoder, the policy and the loss. Under torchrun DDP
    wraps this module, so every parameter that trains is used inside the forward whose backward it hooks."""

    def __init__(self, model, scale, chordal):
        super().__init__()
        self.model = model
        self.scale = scale
        self.chordal = chordal

    def forward(self, tracks, plan, step, cur, goal, target, mask):
        pred = self.model.predict(tracks, plan, step, cur, goal)
        return weighted_se(pred, target, mask, self.scale, self.chordal)


def train(args, par, loss_module, draw):
    """The shared loop (t2a_training.train_loop) over the demos -> (ema, steps, samples, losses, seconds)."""
    loss_fn = par.wrap(loss_module)
    return t2a_training.train_loop(args, par, loss_module.model, lambda: (loss_fn(*draw()), ""))


if __name__ == "__main__":
    sys.exit(main())
