#!/usr/bin/env python3
"""The robustness protocol's table (tools/eval-robustness.sh) from t2a-eval's JSON records.

Each row: success with every stage of the main job (residual by level, and open loop), with the track model alone
(open loop), and each figure's change from the clean row on the same tasks and seeds (a row run on fewer seeds is
compared with the clean row's episodes of those seeds). Standard library only.
Usage: python3 tools/robustness_table.py DIR [--rows clean,light,...]
"""
import argparse
import json
import os
import sys

LEVELS = ["MG", "G", "CG", "TG"]


def load(path):
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def rate(records, mode, keys=None, level=None):
    """(successes, episodes) of `mode`, on the (task, seed) keys given (all when None), at `level` (all when None)."""
    chosen = [r for r in records if r["mode"] == mode and (level is None or r["level"] == level)
              and (keys is None or (r["task"], r["seed"]) in keys)]
    return sum(1 for r in chosen if r["success"]), len(chosen)


def percent(s_n):
    s, n = s_n
    return 100.0 * s / n if n else float("nan")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir")
    ap.add_argument("--rows", default=None, help="rows in order, separated by commas (or by semicolons where a row lists factors) (default: every ROW.main.json)")
    args = ap.parse_args()
    if args.rows:
        rows = args.rows.split(";" if ";" in args.rows else ",")
    else:
        rows = sorted(f[:-len(".main.json")] for f in os.listdir(args.dir) if f.endswith(".main.json"))
    clean_main = load(os.path.join(args.dir, "clean.main.json"))
    clean_alone = load(os.path.join(args.dir, "clean.alone.json"))
    print("| variation | residual MG | G | CG | TG | residual all | vs clean | open loop | vs clean "
          "| track model alone | vs clean |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for row in rows:
        main_r = load(os.path.join(args.dir, row + ".main.json"))
        alone_r = load(os.path.join(args.dir, row + ".alone.json"))
        if main_r is None:
            print(f"| {row} | (not run) |||||||||")
            continue
        keys = {(r["task"], r["seed"]) for r in main_r}
        cells = []
        for level in LEVELS:
            s, n = rate(main_r, "residual", level=level)
            cells.append(f"{s}/{n}")
        res = rate(main_r, "residual")
        ol = rate(main_r, "open-loop")

        def change(now, clean_records, mode):
            if clean_records is None:
                return "-"
            base = rate(clean_records, mode, keys)
            if base[1] != now[1]:
                return "-"
            return f"{percent(now) - percent(base):+.0f} pts"

        alone = rate(alone_r, "open-loop") if alone_r is not None else (0, 0)
        alone_text = f"{alone[0]}/{alone[1]}" if alone_r is not None else "(not run)"
        print(f"| {row} | " + " | ".join(cells) + f" | {res[0]}/{res[1]} ({percent(res):.0f} %) | "
              f"{change(res, clean_main, 'residual')} | {ol[0]}/{ol[1]} | {change(ol, clean_main, 'open-loop')} | "
              f"{alone_text} | {change(alone, clean_alone, 'open-loop') if alone_r is not None else '-'} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
