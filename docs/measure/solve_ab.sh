# a measurement script, kept as it was run; see docs/benchmarks.md, speed round 21
# other_ab.py (one full solve in a fresh process after a small warm-up) for two checkouts alternately
# usage: bash docs/measure/solve_ab.sh <checkout A> <checkout B> <variant> <SOC points> <cycle> <pairs> [seconds of sleep before each]
for r in $(seq "$6"); do
  for P in "$1" "$2"; do
    sleep "${7:-0}"
    echo -n "$(basename "$P"): "; PYTHONPATH="$P" NUMBA_THREADING_LAYER=omp python "$(dirname "$0")/other_ab.py" "$3" "$4" "$5"
  done
done
