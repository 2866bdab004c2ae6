#!/usr/bin/env bash
# Regenerate the example reports (reproducible: SOURCE_DATE_EPOCH fixed;
# report.pdf differs only in the PDF's own metadata; A4, the default of
# --paper). Needs chromium for --pdf and poppler-utils (pdftoppm) for the
# first-page screenshots.
set -euo pipefail
cd "$(dirname "$0")/../.."
export SOURCE_DATE_EPOCH=1781568000
cargo run --release -q -- report \
  --sweep data/sim/kyiv-rlg/heading-sweep-30 \
  --calibrate-on data/sim/kyiv-rlg/tumble-24 --model full \
  --allan data/sim/kyiv-rlg/heading-sweep-30/steps/step-01.csv.gz \
  --target-arcmin 1 --imu data/sim/kyiv-rlg/paper-rlg-unit11.toml \
  --spec docs/report-example/spec-example.toml \
  --pdf --force --out docs/report-example/kyiv
pdftoppm -r 80 -f 1 -l 1 -singlefile -png \
  docs/report-example/kyiv/report.pdf docs/report-example/kyiv/first-page
cargo run --release -q -- report \
  --calibrate-on docs/report-example/ferraris-input --model full \
  --spec docs/report-example/spec-example.toml \
  --pdf --force --out docs/report-example/ferraris
pdftoppm -r 80 -f 1 -l 1 -singlefile -png \
  docs/report-example/ferraris/report.pdf docs/report-example/ferraris/first-page
