#!/bin/bash
# Turns a sweep's runs into a corpus of maps with truth and merges every run again:
#
#   tools/sweep_corpus.sh SWEEP_DIR CORPUS_DIR MAPMERGE TAG [merge options...]
#
# For each finished run of SWEEP_DIR (`mapmerge sweep --out SWEEP_DIR`), simulates its
# scenario once into CORPUS_DIR/RUN (maps and truth.json, deterministic: the sweep's own maps),
# then writes CORPUS_DIR/RUN/merge-TAG.json, the output of `MAPMERGE merge --json` on the
# run's maps (two runs at a time; its messages in merge-TAG.err). tools/sweep_pairs.py scores
# them against the truth.
set -euo pipefail
sweep=$1 corpus=$2 bin=$(realpath "$3") tag=$4
shift 4
mkdir -p "$corpus"
for r in "$sweep"/runs/*/; do
  name=$(basename "$r") d="$corpus/$(basename "$r")"
  [ -f "$r/rows.json" ] || continue
  if [ ! -f "$d/truth.json" ]; then
    mkdir -p "$d"
    "$bin" simulate "$r/scenario.toml" --out "$d" --quiet > /dev/null
  fi
done
export bin tag
ls -d "$corpus"/*/ | xargs -P 2 -I{} bash -c \
  'cd {} && ls robot*.yaml | sort -V | xargs "$bin" merge --json "$@" > merge-$tag.json 2> merge-$tag.err' _ "$@"
