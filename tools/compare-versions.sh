#!/usr/bin/env bash
# Compares two mapmerge binaries on the development set: the same answers (pose of map b,
# accepted, confidence), the same `--json` output apart from its timings, and the median
# merge time, the two interleaved case by case.
#   tools/compare-versions.sh OLD_BINARY NEW_BINARY DEVSET_DIR [CASES_PER_FAMILY]
# ALGO=A passes `--algo A` to both; FAMILIES="f1 f2" picks the families (default: all seven).
set -euo pipefail
old=$1 new=$2 devset=$3 per=${4:-7}
algo=(${ALGO:+--algo "$ALGO"})
out=$(mktemp)
trap 'rm -f "$out" "$out.json" "$out.err"' EXIT
for fam in ${FAMILIES:-carpin-0.1 carpin-0.2 e5-0.2 e5-0.1 e5-0.05 decline-mirror decline-crops}; do
  n=0
  for d in "$devset/$fam"/*/; do
    n=$((n + 1)); [ "$n" -gt "$per" ] && break
    for bin in "$old" "$new"; do
      # A merge that fails stops the comparison, naming the case, the binary and its error.
      if ! "$bin" merge "$d/a.yaml" "$d/b.yaml" "${algo[@]}" --json > "$out.json" 2> "$out.err"; then
        echo "compare-versions: $bin failed on $fam/$(basename "$d"):" >&2
        head -5 "$out.err" >&2
        exit 1
      fi
      # The whole output without its timings, hashed: whether the two builds give the same
      # JSON, bit for bit (evaluation counts included), beside the answers themselves.
      python3 -c '
import hashlib, json, sys
j = json.load(open(sys.argv[3])); t = j["transforms"][1]
untimed = {k: v for k, v in j.items() if k not in ("seconds", "stages")}
digest = hashlib.sha256(json.dumps(untimed, sort_keys=True).encode()).hexdigest()
print("\t".join(map(str, [sys.argv[1], sys.argv[2], "%.6f" % t["x"], "%.6f" % t["y"],
      "%.6f" % t["theta"], j["accepted"][1], "%.4f" % j["confidence"][1], digest, j["seconds"]])))' \
        "$fam/$(basename "$d")" "$bin" "$out.json" >> "$out"
    done
  done
done
python3 - "$out" "$old" "$new" <<'PY'
import collections, statistics, sys
rows = [l.rstrip("\n").split("\t") for l in open(sys.argv[1])]
by = collections.defaultdict(dict)
for case, binary, *answer, digest, seconds in rows:
    by[case][binary] = (answer, float(seconds), digest)
old, new = sys.argv[2], sys.argv[3]
both = [d for d in by.values() if old in d and new in d]
differ = [c for c, d in by.items() if old in d and new in d and d[old][0] != d[new][0]]
identical = sum(d[old][2] == d[new][2] for d in both)
print(f"{len(both)} cases, {len(both) - len(differ)} with the same answers, "
      f"{identical} with the same JSON apart from timings")
# How far the differing answers are apart: translation (m), rotation (degrees), decision and
# confidence (the issue's "within a cell and 0.1°, the same decisions").
import math
for c in differ:
    (xo, yo, to, ao, co), (xn, yn, tn, an, cn) = (
        [float(v) if i != 3 else v for i, v in enumerate(by[c][b][0])] for b in (old, new))
    dt = math.degrees(abs(math.remainder(tn - to, 2 * math.pi)))
    same = "same decision" if ao == an else f"DECISION {ao} -> {an}"
    print(f"  {c}: {math.hypot(xn - xo, yn - yo):.4f} m, {dt:.4f} deg, {same}, confidence {co:.4f} -> {cn:.4f}")
t_old = statistics.median(d[old][1] for d in both)
t_new = statistics.median(d[new][1] for d in both)
print(f"median merge time: {t_old:.3f} s ({old}), {t_new:.3f} s ({new}), ratio {t_new / t_old:.3f}")
PY
