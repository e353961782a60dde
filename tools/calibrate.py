#!/usr/bin/env python3
"""Fits the merge's confidence model and prints how each statistic separates right from wrong.

Reads the JSON of `mapmerge eval --json` (one or more files), fits a class-balanced logistic
regression of "the match is right" on the six features of `Evidence::features` over every case
whose source is not the held-out one, and prints:

- the separation table (statistic, lowest right, highest wrong, gap) per source and overall;
- the model's constants as Rust (`MODEL` in src/merge/evidence.rs), with the bias shifted so
  that confidence 0.5 lies just above the most confident wrong match of the calibration set;
- the confusion counts at that threshold per source, the held-out source separately.

Usage: tools/calibrate.py --holdout carpin eval1.json [eval2.json ...]
Only the standard library is needed.
"""
import argparse
import json
import math

FEATURES = ["omega", "omega_gap", "kappa_gap", "worst_tile_omega", "discordant", "margin"]
# Above the highest wrong score of the calibration set by this much (in score units).
SAFETY = 0.25


# Statistics that were tried but are not features of the model, from the evidence.
EXTRAS = ["kappa", "worst_tile_kappa", "overlap_fraction", "tolerant_omega", "tolerant_omega_gap", "log_resolution",
          "confidence"]


# Extras that describe the maps rather than the match: fitted with `--with`, not in the
# separation table.
NOT_EVIDENCE = {"log_resolution"}


def kappa(w):
    chance = w["near_walls"] / max(w["known"], 1)
    agreement = w["agreeing"] / max(w["walls"], 1)
    return (agreement - chance) / (1 - chance) if chance < 1 else 0.0


def tolerant_omega(w):
    """ω within a cell's tolerance (`WallAgreement::tolerant_omega`)."""
    return 1 - w.get("far_disagreeing", 0) / max(w["known"], 1)


def tolerant_gap(e):
    """The winner's tolerant ω minus the rival's, capped like the ω gap (0.1)."""
    rival = e.get("rival")
    if not rival or rival["overlap_cells"] == 0:
        return 0.1
    return min(0.1, tolerant_omega(e["searched"]["walls"]) - tolerant_omega(rival["walls"]))


def load(files):
    rows = []
    for f in files:
        for r in json.load(open(f))["results"]:
            if r.get("features") is None:
                continue
            e = r["evidence"]
            # Older builds' eval JSON has no `resolution`: only `--with log_resolution` needs it.
            log_resolution = math.log(r["resolution"]) if r.get("resolution") else math.nan
            extras = [kappa(e["searched"]["walls"]), e["tiles"]["worst_kappa"], e["overlap_fraction"],
                      tolerant_omega(e["searched"]["walls"]), tolerant_gap(e), log_resolution,
                      r["confidence"]]
            rows.append((r["features"] + extras, 1 if r["right"] else 0, r["source"], r["family"] + "/" + r["case"],
                         f))
    return rows


def separation(rows):
    print("| statistic | source | right: lowest | wrong: highest | gap |")
    print("| --- | --- | --- | --- | --- |")
    for k, name in enumerate(FEATURES + EXTRAS):
        if name in NOT_EVIDENCE:
            continue
        for src in sorted({r[2] for r in rows}) + ["all"]:
            sel = [r for r in rows if src == "all" or r[2] == src]
            right = [r[0][k] for r in sel if r[1]]
            wrong = [r[0][k] for r in sel if not r[1]]
            if not right or not wrong:
                continue
            lo, hi = min(right), max(wrong)
            if name == "discordant":  # lower is better
                lo, hi = max(right), min(wrong)
                print(f"| {name} (lower is better: highest right, lowest wrong) | {src} | {lo:.3f} | {hi:.3f} | {hi - lo:+.3f} |")
            else:
                print(f"| {name} | {src} | {lo:.3f} | {hi:.3f} | {lo - hi:+.3f} |")


def fit(rows, iterations=3000, rate=1.0, l2=1e-3):
    n = len(rows[0][0])
    mu = [sum(r[0][k] for r in rows) / len(rows) for k in range(n)]
    sd = [max(1e-6, math.sqrt(sum((r[0][k] - mu[k]) ** 2 for r in rows) / len(rows))) for k in range(n)]
    z = [[(r[0][k] - mu[k]) / sd[k] for k in range(n)] for r in rows]
    pos = sum(r[1] for r in rows)
    neg = len(rows) - pos
    w = [0.0] * (n + 1)
    for _ in range(iterations):
        g = [0.0] * (n + 1)
        for zi, r in zip(z, rows):
            s = w[0] + sum(a * b for a, b in zip(w[1:], zi))
            p = 1.0 / (1.0 + math.exp(-max(-30.0, min(30.0, s))))
            d = (p - r[1]) * (1.0 / pos if r[1] else 1.0 / neg)
            g[0] += d
            for k in range(n):
                g[k + 1] += d * zi[k]
        for k in range(n + 1):
            w[k] -= rate * (g[k] + (l2 * w[k] if k else 0.0))
    return w, mu, sd


def score(model, x):
    w, mu, sd = model
    return w[0] + sum(w[k + 1] * (x[k] - mu[k]) / sd[k] for k in range(len(mu)))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--holdout", required=True, help="source kept out of the fit (e.g. carpin)")
    ap.add_argument("--with", dest="extra", default="",
                    help="comma-separated statistics of the separation table fitted beside the six features "
                         "(an experiment: the model printed then has more weights than MODEL)")
    ap.add_argument("--safety", type=float, default=SAFETY,
                    help=f"how far above the most confident wrong calibration match 0.5 lies, in the logistic's units "
                         f"(default {SAFETY})")
    ap.add_argument("files", nargs="+")
    a = ap.parse_args()
    rows = load(a.files)
    print("## Separation of each statistic (all cases)\n")
    separation(rows)
    names = FEATURES + EXTRAS
    extra = [x for x in a.extra.split(",") if x]
    unknown = [x for x in extra if x not in EXTRAS]
    if unknown:
        raise SystemExit(f"--with: no statistic {', '.join(unknown)}; the ones to add are {', '.join(EXTRAS)}")
    fitted = list(range(len(FEATURES))) + [names.index(x) for x in extra]
    for k in fitted:
        missing = next((r for r in rows if math.isnan(r[0][k])), None)
        if missing:
            raise SystemExit(f"--with {names[k]}: {missing[4]} has a result without it ({missing[3]}): "
                             "the eval JSON of an older build; run `mapmerge eval --json` again")
    rows = [([r[0][k] for k in fitted],) + r[1:] for r in rows]
    cal = [r for r in rows if r[2] != a.holdout]
    model = fit(cal)
    threshold = max(score(model, r[0]) for r in cal if not r[1]) + a.safety
    w, mu, sd = model
    print("\n## Model (src/merge/evidence.rs)\n")
    print("pub const MODEL: ConfidenceModel = ConfidenceModel {")
    print(f"    bias: {w[0] - threshold:.6},")
    print("    weights: [" + ", ".join(f"{v:.6}" for v in w[1:]) + "],")
    print("    means: [" + ", ".join(f"{v:.6}" for v in mu) + "],")
    print("    sds: [" + ", ".join(f"{v:.6}" for v in sd) + "],")
    print("};")
    print(f"\n## At confidence 0.5 (held out: {a.holdout})\n")
    print("| source | part | right accepted | right declined | wrong accepted | wrong declined |")
    print("| --- | --- | --- | --- | --- | --- |")
    for src in sorted({r[2] for r in rows}):
        sel = [r for r in rows if r[2] == src]
        acc = [score(model, r[0]) > threshold for r in sel]
        ra = sum(1 for r, x in zip(sel, acc) if r[1] and x)
        rd = sum(1 for r, x in zip(sel, acc) if r[1] and not x)
        wa = sum(1 for r, x in zip(sel, acc) if not r[1] and x)
        wd = sum(1 for r, x in zip(sel, acc) if not r[1] and not x)
        part = "held out" if src == a.holdout else "calibration"
        print(f"| {src} | {part} | {ra} | {rd} | {wa} | {wd} |")


if __name__ == "__main__":
    main()
