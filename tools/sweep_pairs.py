#!/usr/bin/env python3
"""Scores the merges of tools/sweep_corpus.sh against the truth, per map and per pair.

usage: tools/sweep_pairs.py MERGE.json CORPUS_DIR [--mapmerge BIN] [--pairs OUT.json] [--list]

Per map (map k in map 0's frame, as the merge placed it) and per searched pair (map j in map
i's frame, as the pair's match found it): right when the centre of the moved map's known
cells (read with `mapmerge info --json`) lands within 0.25 m of where the truth puts it and
the rotation is within 2° (the sweep's criterion). Prints the maps' success / wrong-accept / declined counts by robot count, the
pairs' accepted right and wrong counts, and with --list every wrongly accepted map.
--pairs writes the pairs in the shape tools/calibrate.py reads (source "arena"), with each
pair's evidence. Only the standard library is needed.
"""
import argparse
import collections
import glob
import json
import math
import os
import subprocess

RIGHT_M, RIGHT_DEG = 0.25, 2.0


def relative(a, b):
    """The pose of frame b in frame a (both poses in the world), as (x, y, theta)."""
    c, s = math.cos(a["theta"]), math.sin(a["theta"])
    dx, dy = b["x"] - a["x"], b["y"] - a["y"]
    return (c * dx + s * dy, -s * dx + c * dy, b["theta"] - a["theta"])


def apply(p, q):
    c, s = math.cos(p[2]), math.sin(p[2])
    return (c * q[0] - s * q[1] + p[0], s * q[0] + c * q[1] + p[1])


def known_centre(mapmerge, run, yaml_file):
    """The centre of the box of a map's known cells in its own frame, as the sweep scores it
    (`search::cases::known_centre`), from `mapmerge info --json`."""
    out = subprocess.run([mapmerge, "info", "--json", yaml_file], cwd=run, capture_output=True, text=True)
    if out.returncode != 0:
        raise ValueError(f"{os.path.join(run, yaml_file)}: {out.stderr.strip()}")
    info = json.loads(out.stdout)
    (i0, j0, i1, j1), origin, r = info["known_bounds"], info["origin"], info["resolution"]
    return (origin[0] + (i0 + i1 + 1) * r / 2, origin[1] + (j0 + j1 + 1) * r / 2)


def error(found, truth, centre):
    """Metres between where `found` and `truth` put `centre`, and degrees between them."""
    a, b = apply(found, centre), apply(truth, centre)
    turn = abs((found[2] - truth[2] + math.pi) % (2 * math.pi) - math.pi)
    return math.hypot(a[0] - b[0], a[1] - b[1]), math.degrees(turn)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("merge_json", help="the file name of the merges in each run folder, e.g. merge-default.json")
    ap.add_argument("corpus")
    ap.add_argument("--mapmerge", default="mapmerge", help="the mapmerge binary (default: on PATH)")
    ap.add_argument("--pairs", help="write the labelled pairs here")
    ap.add_argument("--list", action="store_true", help="list the wrongly accepted maps")
    a = ap.parse_args()
    maps = collections.defaultdict(collections.Counter)
    pairs, wrong_maps = [], []
    for run in sorted(glob.glob(os.path.join(a.corpus, "*", ""))):
        name = os.path.basename(run.rstrip("/"))
        try:
            truth = json.load(open(os.path.join(run, "truth.json")))
            merge = json.load(open(os.path.join(run, a.merge_json)))
        except (OSError, ValueError) as e:
            print(f"{name}: skipped ({e})")
            continue
        frames = [m["frame_in_world"] for m in truth["maps"]]
        centres = [known_centre(a.mapmerge, run, m["file"]) for m in truth["maps"]]
        n = len(frames)
        for k in range(1, n):
            t = merge["transforms"][k]
            e_m, e_deg = error((t["x"], t["y"], t["theta"]), relative(frames[0], frames[k]), centres[k])
            right = e_m <= RIGHT_M and e_deg <= RIGHT_DEG
            verdict = ("success" if right else "wrong") if merge["accepted"][k] else "declined"
            maps[n][verdict] += 1
            maps["all"][verdict] += 1
            if verdict == "wrong":
                wrong_maps.append(f"{name} map {k}: confidence {merge['confidence'][k]:.2f}, {e_m:.2f} m {e_deg:.1f}°: {merge['reasons'][k]}")
        for p in merge.get("pairs", []):
            i, j, q = p["i"], p["j"], p["pose"]
            e_m, e_deg = error((q["x"], q["y"], q["theta"]), relative(frames[i], frames[j]), centres[j])
            pairs.append({
                "source": "arena", "family": "arena-" + name.split("-")[0], "case": f"{name}/{i}-{j}",
                "features": p["features"], "evidence": p.get("evidence"), "confidence": p["confidence"],
                "accepted": p["accepted"], "right": e_m <= RIGHT_M and e_deg <= RIGHT_DEG,
                "error_m": e_m, "error_deg": e_deg,
            })
    for group in ["all"] + sorted(k for k in maps if k != "all"):
        c = maps[group]
        total = sum(c.values())
        label = "all maps" if group == "all" else f"{group} robots"
        print(f"{label}: {total} maps, success {c['success']} ({100 * c['success'] / max(total, 1):.1f} %), "
              f"wrong accepts {c['wrong']} ({100 * c['wrong'] / max(total, 1):.1f} %), declined {c['declined']}")
    ra = sum(p["right"] and p["accepted"] for p in pairs)
    wa = sum(not p["right"] and p["accepted"] for p in pairs)
    print(f"pairs: {len(pairs)}, right {sum(p['right'] for p in pairs)}; accepted right {ra}, accepted wrong {wa}")
    if a.list:
        print("\n".join(wrong_maps))
    if a.pairs:
        json.dump({"results": pairs}, open(a.pairs, "w"))


if __name__ == "__main__":
    main()
