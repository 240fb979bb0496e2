#!/usr/bin/python3
"""Runs the C++ network benchmark (bench_nn) and the same shapes in PyTorch, at 1 and 2 threads, and prints a table
of both times, the ratio C++ / PyTorch and the GFLOP/s achieved.

  /usr/bin/python3 benchmarks/compare_pytorch.py [--bench build-nn/benchmarks/bench_nn] [--threads 1 2]

PyTorch is measured at its best: one child process per configuration, with torch.set_num_threads(n) and OpenMP's
and OpenBLAS's thread counts set explicitly (both "n" and "1" for OpenBLAS are tried at n > 1, the faster is kept),
OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE removed from the child's environment only (they can force slower kernels),
glibc malloc told to keep freed memory (MALLOC_MMAP_THRESHOLD_, MALLOC_TRIM_THRESHOLD_, MALLOC_TOP_PAD_) so that
a forward does not pay first-touch page faults again, under torch.inference_mode, after warm-up runs.
Times are medians of several runs; the C++ side uses Google Benchmark's repetitions (median).

The *_bf16 rows compare the C++ bf16 path (AVX512_BF16) with PyTorch's bf16 at its best: each shape runs under
torch.autocast("cpu", dtype=torch.bfloat16) and with the weights and inputs cast to bf16 (for the DiT: every
layer but the timestep embedding's frequencies, which the reference computes in fp32), and the faster is kept.
The peak rows are our own register-only kernels (vfmadd231ps, vdpbf16ps): the machine's fp32 and bf16 ceilings.
"""

import argparse
import json
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

CHILD = r"""
import copy, json, math, os, statistics, sys, time
import torch
sys.path.insert(0, os.path.join(sys.argv[1], "tools"))
import t2a_reference_model as ref
threads = int(sys.argv[2])
only = set(sys.argv[3].split(","))
torch.set_num_threads(threads)
torch.manual_seed(0)
results = {}

def timeit(name, fn, flops, reps, warm=2):
    for _ in range(warm):
        fn()
    times = []
    for _ in range(reps):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    results[name] = {"ms": 1e3 * statistics.median(times), "gflops": flops / statistics.median(times) * 1e-9}
    return results[name]

def timeit_bf16(name, variants, flops, reps, warm=2):
    # variants: {label: fn}; keeps the fastest that runs, with its label.
    best = None
    for label, fn in variants.items():
        try:
            r = dict(timeit(name, fn, flops, reps, warm))
        except Exception as e:  # a variant PyTorch cannot run (an op without bf16) is skipped
            print(f"{name} {label}: {e}", file=sys.stderr)
            continue
        r["variant"] = label
        if best is None or r["ms"] < best["ms"]:
            best = r
    if best is None:
        results.pop(name, None)
    else:
        results[name] = best

def autocast(fn):
    def run():
        with torch.autocast("cpu", dtype=torch.bfloat16):
            return fn()
    return run

bf16 = torch.bfloat16

with torch.inference_mode():
    a = torch.randn(400, 1024)
    lin = torch.nn.Linear(1024, 4096)
    if "gemm" in only:
        timeit("gemm", lambda: lin(a), 2.0 * 400 * 1024 * 4096, 20)
    if "gemm_bf16" in only:
        lin16, a16 = copy.deepcopy(lin).to(bf16), a.to(bf16)
        timeit_bf16("gemm_bf16", {"autocast": autocast(lambda: lin(a)), "bf16 weights": lambda: lin16(a16)},
                    2.0 * 400 * 1024 * 4096, 20)
    for p, heads in ((400, 16), (404, 8)):
        if f"attn{p}" not in only and f"attn{p}_bf16" not in only:
            continue
        d = heads * 64
        qkv = torch.randn(1, p, 3 * d) * 2
        def attn(qkv=qkv, p=p, heads=heads, d=d):
            t = qkv.reshape(1, p, 3, heads, 64).permute(2, 0, 3, 1, 4)
            q, k, v = t[0], t[1], t[2]
            w = ((q * 0.125) @ k.transpose(-2, -1)).softmax(dim=-1)
            return (w @ v).transpose(1, 2).reshape(1, p, d)
        flops = 4.0 * heads * p * p * 64
        if f"attn{p}" in only:
            timeit(f"attn{p}", attn, flops, 20)
        if f"attn{p}_bf16" in only:
            qkv16 = qkv.to(bf16)
            timeit_bf16(f"attn{p}_bf16", {"autocast": autocast(attn), "bf16 weights": lambda: attn(qkv16)}, flops, 20)
    dit_keys = {"block", "forward", "block_bf16", "forward_bf16"}
    if dit_keys & only:
        model = ref.TrackDiT(horizon=8, hidden=1024, depth=24, num_heads=16, num_points=400,
                             with_vision_encoder=False).eval()
        x = torch.rand(1, 16, 400) * 2 - 1
        t = torch.tensor([500.0])
        z = torch.rand(1, 1024)
        h = model.x_embedder(x.transpose(1, 2))
        c = model.condition(t, z)
        D, P, H = 1024.0, 400.0, 4096.0
        per_block = 2 * P * D * 3 * D + 2 * P * D * D + 4 * P * D * H + 2 * D * 6 * D + 16 * 4 * P * P * 64
        total = 24 * per_block + 2 * P * 16 * D + 4 * D * D + 2 * P * D * 32
        if "block" in only:
            timeit("block", lambda: model.blocks[0](h, c), per_block, 10)
        if "forward" in only:
            timeit("forward", lambda: model(x, t, z), total, 5, warm=2)
        if {"block_bf16", "forward_bf16"} & only:
            m16 = copy.deepcopy(model).to(bf16)
            h16, c16, x16, z16 = h.to(bf16), c.to(bf16), x.to(bf16), z.to(bf16)
            def forward16():
                # The reference computes the frequencies in fp32; the rest runs in bf16.
                freq = ref.timestep_frequency_embedding(t, m16.t_embedder.freq_dim).to(bf16)
                cc = m16.t_embedder.mlp(freq) + m16.y_embedder(z16)
                hh = m16.x_embedder(x16.transpose(1, 2))
                if m16.pos_embed is not None:
                    hh = hh + m16.pos_embed
                for block in m16.blocks:
                    hh = block(hh, cc)
                return m16.final_layer(hh, cc)
            if "block_bf16" in only:
                timeit_bf16("block_bf16", {"autocast": autocast(lambda: model.blocks[0](h, c)),
                                           "bf16 weights": lambda: m16.blocks[0](h16, c16)}, per_block, 10)
            if "forward_bf16" in only:
                timeit_bf16("forward_bf16", {"autocast": autocast(lambda: model(x, t, z)), "bf16 weights": forward16},
                            total, 5)
    if "encoder" in only or "encoder_bf16" in only:
        enc = ref.ResNet18GN().eval()
        imgs = torch.rand(2, 3, 128, 128) * 255
        flops = float(sys.argv[4])
        if "encoder" in only:
            timeit("encoder", lambda: enc(imgs), flops, 20)
        if "encoder_bf16" in only:
            enc16, imgs16 = copy.deepcopy(enc).to(bf16), imgs.to(bf16)
            timeit_bf16("encoder_bf16", {"autocast": autocast(lambda: enc(imgs)), "bf16 weights": lambda: enc16(imgs16)},
                        flops, 20)
print(json.dumps(results))
"""

# C++ benchmark name -> (key, thread count)
def cpp_key(name):
    base = name.split("/")
    args = {}
    for part in base[1:]:
        if ":" in part:
            k, v = part.split(":", 1)
            args[k] = v
    threads = int(args.get("threads", "1"))
    suffix = "_bf16" if args.get("bf16") == "1" else ""
    kind = base[0]
    if kind == "BM_Gemm":
        return "gemm" + suffix, threads
    if kind == "BM_AttentionCore":
        return "attn" + args["tokens"] + suffix, threads
    if kind == "BM_DiTBlock":
        return "block" + suffix, threads
    if kind == "BM_DiTForward":
        return "forward" + suffix, threads
    if kind == "BM_Encoder":
        return "encoder" + suffix, threads
    if kind == "BM_PeakFp32":
        return "peak_fp32", threads
    if kind == "BM_PeakBf16":
        return "peak_bf16", threads
    return None, threads


LABELS = {
    "gemm": "sgemm 400x1024x4096 (+bias)",
    "attn400": "attention core 400 tok, 16x64",
    "attn404": "attention core 404 tok, 8x64",
    "block": "DiT block (D 1024, 400 tok)",
    "forward": "DiT forward (24 blocks)",
    "encoder": "ResNet18-GN, two 128x128",
    "peak_fp32": "peak fp32 (own FMA kernel)",
    "peak_bf16": "peak bf16 (own vdpbf16ps kernel)",
}
for _k in ("gemm", "attn400", "attn404", "block", "forward", "encoder"):
    LABELS[_k + "_bf16"] = LABELS[_k].replace("sgemm", "gemm") + " [bf16]"


CPP_NAMES = {"gemm": "BM_Gemm/", "attn400": "BM_AttentionCore/.*tokens:400", "attn404": "BM_AttentionCore/.*tokens:404",
             "block": "BM_DiTBlock/", "forward": "BM_DiTForward/", "encoder": "BM_Encoder/",
             "peak_fp32": "BM_PeakFp32/", "peak_bf16": "BM_PeakBf16/"}


def cpp_filter(key):
    base = key[:-5] if key.endswith("_bf16") and not key.startswith("peak") else key
    return CPP_NAMES[base]


def run_cpp(bench, threads, repetitions, keys):
    names = "|".join(sorted({cpp_filter(k) for k in keys}))
    cmd = [bench, "--benchmark_format=json", f"--benchmark_filter=({names})"]
    if repetitions > 1:
        cmd += [f"--benchmark_repetitions={repetitions}", "--benchmark_report_aggregates_only=true"]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    data = json.loads(out)
    res = {}
    use_median = any(b.get("aggregate_name") == "median" for b in data["benchmarks"])
    for b in data["benchmarks"]:
        if use_median and b.get("aggregate_name") != "median":
            continue
        if b.get("error_occurred"):
            continue
        key, t = cpp_key(b["run_name"])
        if key is None or t not in threads or key not in keys:
            continue
        ms = b["real_time"] * {"ms": 1.0, "us": 1e-3, "ns": 1e-6, "s": 1e3}[b["time_unit"]]
        res[(key, t)] = {"ms": ms, "gflops": b.get("GFLOP/s", 0.0)}
    return res, data.get("context", {})


def torch_env(threads, blas_threads):
    env = dict(os.environ)
    env.pop("OPENBLAS_CORETYPE", None)
    env.pop("OPENBLAS_L2_SIZE", None)
    env["OMP_NUM_THREADS"] = str(threads)
    env["OPENBLAS_NUM_THREADS"] = str(blas_threads)
    env["MKL_NUM_THREADS"] = str(threads)
    env["MALLOC_MMAP_THRESHOLD_"] = str(1 << 31)
    env["MALLOC_TRIM_THRESHOLD_"] = str(1 << 34)
    env["MALLOC_TOP_PAD_"] = str(1 << 30)
    return env


def run_torch(threads, keys, encoder_flops):
    best = {}
    configs = [threads] if threads == 1 else [threads, 1]
    for blas in configs:
        cmd = ["/usr/bin/python3", "-c", CHILD, ROOT, str(threads), ",".join(keys), str(encoder_flops)]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True, env=torch_env(threads, blas)).stdout
        res = json.loads(out.strip().splitlines()[-1])
        for k, v in res.items():
            v["config"] = f"torch {threads} thr, OpenBLAS {blas}" + (f", {v['variant']}" if "variant" in v else "")
            if k not in best or v["ms"] < best[k]["ms"]:
                best[k] = v
    return best


def encoder_flops(size=128):
    f = 0.0
    def conv(hw, cin, cout, k):
        return 2.0 * hw * hw * cin * cout * k * k
    s = size // 2
    f += conv(s, 3, 64, 7)
    s //= 2
    widths = [64, 128, 256, 512]
    cin = 64
    for i, w in enumerate(widths):
        if i:
            s //= 2
        f += conv(s, cin, w, 3) + conv(s, w, w, 3) + (conv(s, cin, w, 1) if i else 0)
        f += 2 * conv(s, w, w, 3)
        cin = w
    return 2 * f


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--bench", default=os.path.join(ROOT, "build-nn", "benchmarks", "bench_nn"))
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--repetitions", type=int, default=3)
    parser.add_argument("--only", default="gemm,attn400,attn404,block,forward,encoder,"
                        "gemm_bf16,attn400_bf16,attn404_bf16,block_bf16,forward_bf16,encoder_bf16,peak_fp32,peak_bf16")
    args = parser.parse_args()
    keys = args.only.split(",")
    if not os.path.exists(args.bench):
        sys.exit(f"compare_pytorch: no benchmark binary at {args.bench} (build the bench_nn target)")
    t0 = time.time()
    cpp, context = run_cpp(args.bench, args.threads, args.repetitions, keys)
    have_torch = subprocess.run(["/usr/bin/python3", "-c", "import torch"], capture_output=True).returncode == 0
    rows = []
    for t in args.threads:
        torch_keys = [k for k in keys if not k.startswith("peak")]
        pt = run_torch(t, torch_keys, encoder_flops()) if have_torch and torch_keys else {}
        for k in keys:
            c = cpp.get((k, t))
            p = pt.get(k)
            if c is None:
                continue
            rows.append((k, t, c, p))
    print(f"# C++: {args.bench}, {context.get('num_cpus', '?')} CPUs; PyTorch: /usr/bin/python3 "
          f"({'present' if have_torch else 'absent'}); {time.time() - t0:.0f} s")
    print(f"{'shape':34s} {'thr':>3s} {'C++ ms':>9s} {'GFLOP/s':>8s} {'torch ms':>9s} {'GFLOP/s':>8s} {'ratio':>6s}  "
          "torch config")
    for k, t, c, p in rows:
        if p:
            print(f"{LABELS[k]:34s} {t:3d} {c['ms']:9.2f} {c['gflops']:8.1f} {p['ms']:9.2f} {p['gflops']:8.1f} "
                  f"{c['ms'] / p['ms']:6.2f}  {p['config']}")
        else:
            print(f"{LABELS[k]:34s} {t:3d} {c['ms']:9.2f} {c['gflops']:8.1f} {'-':>9s} {'-':>8s} {'-':>6s}")
    print("ratio = C++ time / PyTorch time (below 1: C++ faster)")


if __name__ == "__main__":
    main()
