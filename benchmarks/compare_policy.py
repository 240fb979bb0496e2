#!/usr/bin/python3
"""One residual-policy control step (paper size: 12 blocks, hidden 512, 8 heads, 400 + 4 tokens; ResNet18-GN on
the current 128x128 image) in C++ (bench_policy) and in PyTorch (tools/t2a_reference_policy.py --bench), measured
in the same run, at 1 and 2 threads. PyTorch runs in a child process as compare_pytorch.py does: its thread
counts set, OPENBLAS_CORETYPE / OPENBLAS_L2_SIZE removed, malloc told to keep freed memory; at 2 threads both
OPENBLAS_NUM_THREADS=2 and =1 are tried and the faster kept (its two pools otherwise contend).

  /usr/bin/python3 benchmarks/compare_policy.py [--bench build/benchmarks/bench_policy]
"""

import argparse
import json
import os
import re
import subprocess
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def torch_ms(threads, openblas_threads):
    out = subprocess.run([sys.executable, os.path.join(ROOT, "tools", "t2a_reference_policy.py"), "--bench",
                          "--threads", str(threads), "--repeats", "7", "--env", f"OPENBLAS_NUM_THREADS={openblas_threads}"],
                         check=True, capture_output=True, text=True).stdout
    m = re.search(r"policy transformer .*? median ([0-9.]+) ms .*encoder, one 128x128 image, median ([0-9.]+) ms", out)
    if not m:
        sys.exit("could not read the PyTorch timing from:\n" + out)
    return float(m.group(1)), float(m.group(2))


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bench", default=os.path.join(ROOT, "build", "benchmarks", "bench_policy"))
    args = p.parse_args()
    res = subprocess.run([args.bench, "--benchmark_repetitions=3", "--benchmark_report_aggregates_only=true",
                          "--benchmark_format=json"], check=True, capture_output=True, text=True)
    cpp = {}
    for b in json.loads(res.stdout)["benchmarks"]:
        if b.get("aggregate_name") == "median" and not b.get("error_occurred"):
            parts = b["run_name"].split("/")
            args = dict(p.split(":", 1) for p in parts[1:] if ":" in p)
            cpp[(parts[0], int(args["threads"]), int(args.get("bf16", "0")))] = b["real_time"]
    print("shape: 12 blocks, hidden 512, 8 heads, 400 track + 4 plan tokens; encoder on one 128x128 image")
    print(f"{'threads':>7} {'C++ blocks':>11} {'C++ step':>9} {'torch blocks':>13} {'torch step':>11} {'ratio step':>11}"
          f"  {'bf16 blocks':>11} {'bf16 step':>10}  torch config")
    for threads in (1, 2):
        best = None
        for ob in ((1,) if threads == 1 else (threads, 1)):
            net, enc = torch_ms(threads, ob)
            if best is None or net + enc < best[0] + best[1]:
                best = (net, enc, ob)
        blocks, step = cpp[("BM_PolicyBlocks", threads, 0)], cpp[("BM_PolicyStep", threads, 0)]
        b16, s16 = cpp.get(("BM_PolicyBlocks", threads, 1)), cpp.get(("BM_PolicyStep", threads, 1))
        bf16 = f"{b16:>9.1f}ms {s16:>8.1f}ms" if b16 is not None else f"{'-':>11} {'-':>10}"
        tstep = best[0] + best[1]
        print(f"{threads:>7} {blocks:>9.1f}ms {step:>7.1f}ms {best[0]:>11.1f}ms {tstep:>9.1f}ms {step / tstep:>11.2f}  "
              f"{bf16}  torch {threads} thr, OpenBLAS {best[2]}")
    print("ratio = C++ time / PyTorch time (below 1: C++ faster); step = blocks + encoder; budget at 5 Hz: 200 ms;\n"
          "bf16: the C++ bf16 path (AVX512_BF16), '-' where the processor lacks it")


if __name__ == "__main__":
    main()
