#!/usr/bin/python3
"""The reference's cost of one prediction next to bench_predict: the released DiT-L/2 (depth 24, hidden 1024,
16 heads, 400 points) with the ResNet18-GN encoder, in PyTorch, as the reference samples: 250 respaced steps, the
encoder run on both images at every step (two ResNets per step). One step is timed (median of a few, after
warm-up) and multiplied by 250; then bench_predict is run for the same table. As compare_pytorch.py does,
PyTorch runs in a child process with its thread counts set, OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE removed (they
can force slower kernels; here they made a step 3x slower) and glibc malloc told to keep freed memory.

  /usr/bin/python3 benchmarks/compare_predict.py [--bench build/benchmarks/bench_predict] [--threads 2]
"""

import argparse
import os
import statistics
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(os.path.dirname(HERE), "tools"))


def torch_step_seconds(threads, repeats=3):
    import torch
    import t2a_reference_model as ref
    torch.set_num_threads(threads)
    model = ref.TrackDiT(horizon=8, hidden=1024, depth=24, num_heads=16, num_points=400)
    model.eval()
    x = torch.randn(1, 16, 400)
    t = torch.tensor([500.0])
    img = torch.rand(1, 3, 128, 128) * 255
    times = []
    with torch.inference_mode():
        for i in range(repeats + 1):
            t0 = time.perf_counter()
            z = model.encode(img, img)
            model(x, t, z)
            if i:
                times.append(time.perf_counter() - t0)
    return statistics.median(times)


def child_env(threads):
    env = dict(os.environ)
    env.pop("OPENBLAS_CORETYPE", None)
    env.pop("OPENBLAS_L2_SIZE", None)
    env.update({"OMP_NUM_THREADS": str(threads), "OPENBLAS_NUM_THREADS": str(threads),
                "MALLOC_MMAP_THRESHOLD_": str(1 << 40), "MALLOC_TRIM_THRESHOLD_": str(1 << 40),
                "MALLOC_TOP_PAD_": str(1 << 30)})
    return env


def main():
    if len(sys.argv) == 3 and sys.argv[1] == "--child":
        print(torch_step_seconds(int(sys.argv[2])))
        return
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bench", default=os.path.join(HERE, "..", "build", "benchmarks", "bench_predict"))
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--filter", default="BM_Predict")
    args = p.parse_args()
    out = subprocess.run([sys.executable, os.path.abspath(__file__), "--child", str(args.threads)], check=True,
                         env=child_env(args.threads), capture_output=True, text=True).stdout
    step = float(out.strip().splitlines()[-1])
    print(f"PyTorch reference, {args.threads} threads: {step:.2f} s per step (DiT + 2 ResNets), "
          f"DDPM-250 = {250 * step:.0f} s per prediction")
    if os.path.exists(args.bench):
        subprocess.run([args.bench, f"--benchmark_filter={args.filter}"], check=True)


if __name__ == "__main__":
    main()
