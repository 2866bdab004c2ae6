#!/bin/sh
# Regenerates every simulated dataset under data/sim/ (run from the crate
# root, with strapcal on PATH or `alias strapcal='cargo run --release --'`).
# tests/simulate_shipped.rs runs these exact lines into a temporary directory
# and checks that the output is byte-identical to the shipped files.
set -e
strapcal simulate --draw-instance data/sim/kyiv-rlg/paper-rlg-unit11.toml --imu paper-rlg --instance-seed 11 --force
strapcal simulate --procedure tumble-24 --imu data/sim/kyiv-rlg/paper-rlg-unit11.toml --latitude-deg 50.45 --height-m 180 --site Kyiv --seed 1 --dwell-s 2400 --rate-hz 1 --gzip --table-tilt-arcsec 20,-15 --heading-offset-deg 0.25 --mount-arcsec 30,-20,45 --heading-error-arcsec 3 --force --out data/sim/kyiv-rlg/tumble-24
strapcal simulate --procedure heading-sweep-30 --imu data/sim/kyiv-rlg/paper-rlg-unit11.toml --latitude-deg 50.45 --height-m 180 --site Kyiv --seed 2 --dwell-s 2400 --rate-hz 1 --gzip --table-tilt-arcsec 20,-15 --heading-offset-deg 0.25 --mount-arcsec 30,-20,45 --heading-error-arcsec 3 --force --out data/sim/kyiv-rlg/heading-sweep-30
strapcal simulate --draw-instance data/sim/industrial-mems/industrial-mems-unit1.toml --imu industrial-mems --instance-seed 1 --force
strapcal simulate --procedure tumble-24 --imu data/sim/industrial-mems/industrial-mems-unit1.toml --latitude-deg 50.45 --height-m 180 --site Kyiv --seed 1 --dwell-s 60 --rate-hz 50 --gzip --table-tilt-arcsec 20,-15 --heading-offset-deg 0.25 --mount-arcsec 30,-20,45 --heading-error-arcsec 3 --force --out data/sim/industrial-mems/tumble-24
strapcal simulate --procedure rate-table --imu data/sim/industrial-mems/industrial-mems-unit1.toml --latitude-deg 50.45 --height-m 180 --site Kyiv --seed 2 --rate-hz 50 --gzip --table-tilt-arcsec 20,-15 --heading-offset-deg 0.25 --mount-arcsec 30,-20,45 --heading-error-arcsec 3 --force --out data/sim/industrial-mems/rate-table
