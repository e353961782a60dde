#!/usr/bin/env python3
"""Separation of two candidate acceptance statistics that were measured and not taken.

Reads the eval JSON of `mapmerge eval --json` and the `PARTS {...}` lines that a build with
`acceptance-statistics.patch` applied prints to stderr when `MM_PARTS` is set, and prints the
separation rows (statistic, source, lowest right, highest wrong, gap) of:

- tiles_agree: of map 2's walls landing on map 1's known cells, the share in tiles of the
  overlap (those of `WallView::tiles`) whose own best integer shift within ±3 cells lowers
  their mean capped distance to map 1's walls by at most 0.1 cell: do independent parts of
  the overlap agree on the pose?
- relative_disagreement (negated, higher is better): 1 − ω over the disagreement of the maps
  with themselves shifted by one cell (mean over both maps and both axes): ω's disagreement
  relative to what rasterisation alone costs at the maps' cell size.

Usage: tools/experiments/acceptance_statistics.py EVAL_DIR  (eval-*.json and parts-*.txt)
"""
import glob
import json
import sys


def stats(d, omega):
    p = d["parts"]
    walls = sum(t[0] for t in p) or 1
    s = d["self"]
    return {
        "tiles_agree": sum(t[0] for t in p if t[1] <= 0.1) / walls,
        "relative_disagreement": -(1 - omega) / max(1e-9, 1 - sum(s) / 4),
    }


def main():
    folder = sys.argv[1]
    info = {}
    for f in glob.glob(f"{folder}/parts-*.txt"):
        for line in open(f):
            if line.startswith("PARTS "):
                d = json.loads(line[6:])
                info[(round(d["omega"], 12), d["overlap"])] = d
    rows = []
    for f in glob.glob(f"{folder}/eval-*.json"):
        for r in json.load(open(f))["results"]:
            if r.get("features") is None:
                continue
            e = r["evidence"]
            key = (round(e["omega"], 12), e["overlap_cells"])
            if key not in info:
                raise SystemExit(f"{f}: no PARTS line for {r['family']}/{r['case']} in {folder}/parts-*.txt "
                                 "(was the eval run by a build with the patch, with MM_PARTS=1?)")
            rows.append((r, stats(info[key], e["omega"])))
    if not rows:
        raise SystemExit(f"{folder}: no eval-*.json with results")
    print("| statistic | source | right: lowest | wrong: highest | gap |")
    print("| --- | --- | --- | --- | --- |")
    for name in rows[0][1]:
        for src in sorted({r["source"] for r, _ in rows}) + ["all"]:
            sel = [(r, s) for r, s in rows if src == "all" or r["source"] == src]
            right = [s[name] for r, s in sel if r["right"]]
            wrong = [s[name] for r, s in sel if not r["right"]]
            if right and wrong:
                lo, hi = min(right), max(wrong)
                print(f"| {name} | {src} | {lo:.3f} | {hi:.3f} | {lo - hi:+.3f} |")


if __name__ == "__main__":
    main()
