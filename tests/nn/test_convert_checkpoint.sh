#!/bin/sh
# tools/convert_checkpoint.py on checkpoints saved from the reference model (under 'ema', plain, refused layouts),
# then the C++ network loads the result and matches PyTorch. Skipped (exit 77) where /usr/bin/python3 has no torch.
#   test_convert_checkpoint.sh REPO_ROOT LOAD_CHECKPOINT_BINARY
set -eu
root=$1
loader=$2
py=/usr/bin/python3
if ! [ -x "$py" ] || ! "$py" -c "import torch" 2>/dev/null; then
  echo "skipped: $py has no torch"
  exit 77
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$py" - "$root/tools" "$work" <<'PY'
import sys, torch
sys.path.insert(0, sys.argv[1])
import t2a_reference_model as ref
work = sys.argv[2]
torch.manual_seed(3)
m = ref.TrackDiT(horizon=8, hidden=64, depth=2, num_heads=4, num_points=25)
ref.fill_random(m, torch.Generator().manual_seed(5))
m.eval()
images = torch.randint(0, 256, (2, 3, 128, 128), dtype=torch.uint8)
x = torch.rand(1, 16, 25) * 2 - 1
t = torch.tensor([421.0])
with torch.no_grad():
    z = m.encode(images[0:1].float(), images[1:2].float())
    out = m(x, t, z)
torch.save({"ema": m.state_dict(), "model": m.state_dict(), "epoch": 3}, f"{work}/ema.pt")
torch.save(m.state_dict(), f"{work}/plain.pt")
torch.save({"weights": m.state_dict()}, f"{work}/unknown_layout.pt")
torch.save({**m.state_dict(), "blocks.0.attn.q_norm.weight": torch.ones(16)}, f"{work}/unknown_tensor.pt")
bad = dict(m.state_dict())
bad["blocks.1.mlp.fc2.weight"] = bad["blocks.1.mlp.fc2.weight"].t().contiguous()
torch.save(bad, f"{work}/wrong_shape.pt")
bad = dict(m.state_dict())
bad["blocks.0.attn.proj.weight"] = bad["blocks.0.attn.proj.weight"].clone()
bad["blocks.0.attn.proj.weight"][3, 5] = float("nan")
torch.save(bad, f"{work}/nan.pt")
bad = {k: v for k, v in m.state_dict().items() if k != "blocks.0.mlp.fc1.bias"}
torch.save(bad, f"{work}/incomplete.pt")
data = open(f"{work}/plain.pt", "rb").read()
open(f"{work}/truncated.pt", "wb").write(data[: len(data) // 2])
ref.write_safetensors(f"{work}/ref.safetensors", {"images": images.reshape(2, 3, 128, 128), "x": x[0], "t": t,
                                                    "out": out[0]})
PY
"$py" "$root/tools/convert_checkpoint.py" "$work/ema.pt" "$work/ema.safetensors" --num-heads 4 --horizon 8
"$loader" "$work/ema.safetensors" "$work/ref.safetensors"
"$py" "$root/tools/convert_checkpoint.py" "$work/plain.pt" "$work/plain.safetensors" --num-heads 4
"$loader" "$work/plain.safetensors" "$work/ref.safetensors"
# Half-size files: bf16 and f16 tensors, within their rounding of the fp32 reference, on the fp32 path and (where
# the processor has it: auto) the bf16 path.
for dtype in bf16 f16; do
  "$py" "$root/tools/convert_checkpoint.py" "$work/plain.pt" "$work/$dtype.safetensors" --num-heads 4 --dtype $dtype
  full=$(wc -c <"$work/plain.safetensors")
  half=$(wc -c <"$work/$dtype.safetensors")
  [ $((half * 100 / full)) -lt 55 ] || { echo "FAIL: the $dtype file is $half bytes, fp32 $full"; exit 1; }
  "$loader" "$work/$dtype.safetensors" "$work/ref.safetensors" 3e-2 fp32
  "$loader" "$work/$dtype.safetensors" "$work/ref.safetensors" 3e-2 auto
done
# Refusals: exit status 2 and a message naming the problem.
for case in unknown_layout:"unknown checkpoint layout" unknown_tensor:"blocks.0.attn.q_norm.weight" \
    wrong_shape:"tensor 'blocks.1.mlp.fc2.weight' has shape (256, 64), expected (64, 256)" \
    nan:"tensor 'blocks.0.attn.proj.weight' holds NaN" incomplete:"block 0 of 2 is incomplete: missing 'blocks.0.mlp.fc1.bias'" \
    truncated:"truncated.pt: cannot be read by torch.load"; do
  name=${case%%:*}
  want=${case#*:}
  if "$py" "$root/tools/convert_checkpoint.py" "$work/$name.pt" "$work/$name.safetensors" --num-heads 4 \
      2>"$work/err.txt"; then
    echo "FAIL: $name.pt was converted"; exit 1
  fi
  grep -qF "$want" "$work/err.txt" || { echo "FAIL: $name.pt message lacks '$want':"; cat "$work/err.txt"; exit 1; }
done
if "$py" "$root/tools/convert_checkpoint.py" "$work/ema.pt" "$work/x.safetensors" --horizon 4 2>/dev/null; then
  echo "FAIL: a wrong --horizon was accepted"; exit 1
fi
echo "convert_checkpoint: all checks passed"
