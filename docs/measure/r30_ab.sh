#!/bin/bash
# Fresh processes alternately on the code before (a clone at <base>) and this checkout: r30_faults.py's two solves each
# (see docs/benchmarks.md, speed round 30)
# usage: docs/measure/r30_ab.sh <base clone> <variant> <cycle> <SOC points> <pairs>   (from the repository's root)
here=$(pwd)
for i in $(seq 1 $5); do
  echo "base"; PYTHONPATH=$1 NUMBA_THREADING_LAYER=omp python "$here/docs/measure/r30_faults.py" $2 $3 $4 | tail -2
  echo "new"; NUMBA_THREADING_LAYER=omp python "$here/docs/measure/r30_faults.py" $2 $3 $4 | tail -2
done
