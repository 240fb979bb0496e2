#!/bin/sh
# Data-parallel training under torchrun: two CPU ranks (gloo) of tools/train_tracks.py (a point-feature model, a
# fixed number of steps, with --eval) and of tools/train_residual.py (stopped by the time budget, so rank 0's stop
# flag is what ends both ranks at the same step) on a tiny synthetic dataset. --check-replicas makes every rank
# compare its weights and EMA with rank 0's after training and fail if they differ; then the written file must
# load into the model. Skipped (exit 77) where /usr/bin/python3 has no torch with gloo.
#   test_ddp.sh REPO_ROOT
set -eu
root=$1
py=/usr/bin/python3
if ! [ -x "$py" ] || ! "$py" -c "import torch.distributed as d; assert d.is_available() and d.is_gloo_available()" 2>/dev/null; then
  echo "skipped: $py has no torch with gloo"
  exit 77
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
export OMP_NUM_THREADS=1  # torchrun would set it (and say so) for each rank
"$py" "$root/tools/t2a_dataset.py" --synthetic "$work/data" >/dev/null

# --standalone: a local rendezvous on a free port. --redirects 1 --tee 1 (rank stdout to a log file and the
# console): with Python 3.11, torch 1.13's torchrun turns the default "0" into None and fails (an IntFlag change).
ddp() {
  "$py" -m torch.distributed.run --standalone --nproc_per_node 2 --redirects 1 --tee 1 --log_dir "$work/logs" "$@"
}
small="--threads 1 --batch 2 --points 32 --hidden 32 --depth 1 --heads 2 --encoder-width 16 --check-replicas"

ddp "$root/tools/train_tracks.py" --data "$work/data" --out "$work/track.safetensors" --max-steps 3 \
  --point-features layer3 --eval 1 $small
ddp "$root/tools/train_residual.py" --data "$work/data" --out "$work/policy.safetensors" --minutes 0.03 $small

"$py" - "$root/tools" "$work" <<'PY'
import sys
sys.path.insert(0, sys.argv[1])
import torch
import t2a_dataset as ds
import t2a_reference_model as ref
import t2a_reference_policy as pol
work = sys.argv[2]
models = {"track": ref.TrackDiT(horizon=8, hidden=32, depth=1, num_heads=2, encoder_width=16,
                                point_features=("layer3",)),
          "policy": pol.ResidualPolicyRef(depth=1, hidden=32, num_heads=2, encoder_width=16)}
for name, model in models.items():
    tensors, meta = ds.read_safetensors(f"{work}/{name}.safetensors")
    assert all(t.dtype.name == "float32" for t in tensors.values()), name
    model.load_state_dict({k: torch.from_numpy(v.copy()) for k, v in tensors.items()})
    assert meta["train_ranks"] == "2", meta
    steps = int(meta["train_steps"])
    assert steps >= 1 and int(meta["train_samples"]) == 2 * 2 * steps, meta
    print(f"{name}: {len(tensors)} tensors load, {steps} steps on 2 ranks")
assert ds.read_safetensors(f"{work}/track.safetensors")[1]["train_steps"] == "3"
PY
echo "ok: both scripts trained on 2 ranks with identical replicas"
