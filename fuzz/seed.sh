#!/usr/bin/env bash
# Seeds the cargo-fuzz corpora fuzz/corpus/<target>/ (not committed) from real inputs: the
# committed seeds in fuzz/seeds/<target>/ (a small study's results.csv and study.json,
# `ris system` output, PEER AT2 and CSV layouts, command-line values), the first lines of
# the shipped records in data/ (whole, they would make libFuzzer's inputs 350 kB long),
# and the inputs that found bugs, fuzz/corpus-regressions/<target>/.
set -euo pipefail
cd "$(dirname "$0")"
targets=$(sed -n 's/^name = "\(.*\)"$/\1/p' Cargo.toml | grep -v '^ris-fuzz$')
for t in $targets; do
    mkdir -p "corpus/$t"
    if [ -d "seeds/$t" ]; then cp seeds/"$t"/* "corpus/$t/"; fi
    if [ -d "corpus-regressions/$t" ]; then cp corpus-regressions/"$t"/* "corpus/$t/"; fi
done
head -n 120 ../data/surrogate_floor.csv > corpus/csv_record/surrogate_floor_head.csv
for n in 1 2; do
    head -n 80 "../data/free_response_N$n.csv" > "corpus/calibration_record/free_response_N${n}_head.csv"
done
for t in $targets; do echo "$t: $(ls "corpus/$t" | wc -l) inputs"; done
