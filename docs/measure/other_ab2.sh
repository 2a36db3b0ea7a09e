# a measurement script, kept as it was run; see docs/benchmarks.md, speed round 21
# other_ab.py in fresh processes, two checkouts alternately, each after `sleep 8` (old: /tmp/old, a worktree of the commit before)
# usage: bash docs/measure/other_ab2.sh <variant> <SOC points> <cycle> <pairs>
for r in $(seq $4); do
  for side in old new; do
    sleep 8
    if [ $side = old ]; then P=/tmp/old; else P=/work/main; fi
    echo -n "$side: "; PYTHONPATH=$P NUMBA_THREADING_LAYER=omp python /work/main/docs/measure/other_ab.py $1 $2 $3
  done
done
