#!/bin/bash
# usage: screen.sh NAME SEEDS [--set k=v ...]; appends to scratch/NAME.log
. /work/venv/bin/activate
export PYTHONPATH=/work/h-cart MPLBACKEND=Agg OPENBLAS_NUM_THREADS=1
cd /work/h-cart
name=$1; seeds=$2; shift 2
/usr/bin/time -f "CPU %U+%S s wall %e s" nice -n 10 python benchmarks/references.py --agent dqn --env CartPole-v1 --seeds "$seeds" --no-store "$@" >> scratch/$name.log 2>&1
tail -1 scratch/$name.log >> scratch/$name.log
