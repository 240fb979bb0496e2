#!/usr/bin/env python3
"""What the planner's motion model chose (TrackPlannerOptions::motion, `--motion auto`) in t2a-eval's JSON records.

One row per file: the episodes planned from tracks, how many kept the planar refit and how many the full SE(3)
motion, how many full motions went through the support (the evidence's lowest probes more than 1 cm below the
plane) and the largest lift and tilt the full motions had. Then every episode that chose the full motion.
The planning step alone decides, so `t2a-eval ... --control-steps 1` is enough to fill a row.
Standard library only.
Usage: python3 tools/motion_table.py EVAL.json [EVAL.json ...]
"""
import json
import sys


def summary(records):
    planned = [r for r in records if "motion" in r and r.get("mode", "open-loop") == "open-loop"]
    tested = [r["motion"] for r in planned if "lift_m" in r["motion"]]
    return {
        "planned": len(planned),
        "planar": sum(1 for r in planned if r["motion"]["model"] == "planar"),
        "full": [r for r in planned if r["motion"]["model"] == "full"],
        "through": sum(1 for m in tested if m.get("lowest_m", 0.0) < -0.01),
        "lift": max((abs(m["lift_m"]) for m in tested), default=0.0),
        "tilt": max((m["tilt_deg"] for m in tested), default=0.0),
    }


def main(paths):
    print("| records | planned | planar | full | through the support | largest lift | largest tilt (at each plan's reported step) |")
    print("|---|---|---|---|---|---|---|")
    full = []
    for path in paths:
        with open(path) as f:
            s = summary(json.load(f))
        full += [(path, r) for r in s["full"]]
        print(f"| {path} | {s['planned']} | {s['planar']} | {len(s['full'])} | {s['through']} | "
              f"{100 * s['lift']:.1f} cm | {s['tilt']:.1f}° |")
    for path, r in full:
        m = r["motion"]
        print(f"full: {path} {r['task']} #{r['seed']}: step {m['step']}, lift {100 * m['lift_m']:.1f} cm, tilt "
              f"{m['tilt_deg']:.1f}°, tracks {m['full_rms_px']:.2f} px from it, {m['planar_rms_px']:.2f} px from "
              f"the planar refit")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        sys.exit(__doc__)
    main(sys.argv[1:])
