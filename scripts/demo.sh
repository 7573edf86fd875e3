#!/usr/bin/env bash
# The README's run command (`make demo`): a small seed ensemble of the 2D
# isotropic compression made with YADE (yade-batch, two jobs of one thread),
# then its linearity-percolation analysis with granperc, ending in figures.
#   bash scripts/demo.sh [OUTDIR]        (default demo_out; about 1-2 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-demo_out}
SEEDS=${DEMO_SEEDS:-4}
L=${DEMO_L:-20}
mkdir -p "$OUT/states" "$OUT/logs"
TABLE="$OUT/iso2d-demo.table"
{
  echo "description seed L outdir"
  for s in $(seq 1 "$SEEDS"); do echo "demo-seed$s $s $L '$OUT/states'"; done
} > "$TABLE"
echo "demo: $SEEDS seeds of the 2D isotropic compression at L = $L (yade-batch -j2) ..."
export OMP_NUM_THREADS=1 OMP_WAIT_POLICY=PASSIVE MPLBACKEND=Agg
yade-batch -j2 --job-threads 1 --log "$OUT/logs/@.log" --global-log "$OUT/logs/batch.log" \
    "$TABLE" scenarios/iso2d.py > /dev/null 2>&1 || {
  echo "demo: a YADE job failed; see $OUT/logs/" >&2; tail -n 5 "$OUT"/logs/*.log >&2; exit 1; }
ls "$OUT"/states/*.npz | grep -v partial > "$OUT/states.txt"
echo "demo: $(wc -l < "$OUT/states.txt") states made; analysing (all seeds) ..."
granperc analyze $(cat "$OUT/states.txt") -o "$OUT/analysis" --seed-fraction all --jobs 2
/usr/bin/python3 - "$OUT" <<'PY'
import sys, os
import matplotlib; matplotlib.use("Agg")
import matplotlib.pyplot as plt
import granperc
from granperc.plot import plot_state
out = sys.argv[1]
path = open(os.path.join(out, "states.txt")).read().split()[0]
st = granperc.load_state(path)
fig, ax = plt.subplots(figsize=(6, 6))
plot_state(st, ax=ax)
ax.set_title(f"{os.path.basename(path)}: {st.n_grains} grains, {st.n_contacts} contacts")
fig.savefig(os.path.join(out, "analysis", "packing.png"), dpi=120, bbox_inches="tight")
print("demo: packing figure", os.path.join(out, "analysis", "packing.png"))
PY
echo "demo: done. Results in $OUT/analysis:"
ls "$OUT/analysis"
