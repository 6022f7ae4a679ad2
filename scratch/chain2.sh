cd /work/h-cart
. /work/venv/bin/activate
export PYTHONPATH=/work/h-cart MPLBACKEND=Agg OPENBLAS_NUM_THREADS=1
while kill -0 22446 2>/dev/null; do sleep 5; done
echo finished2 >> scratch/l75b128.log
/usr/bin/time -f "CPU %U+%S s wall %e s" nice -n 10 python benchmarks/references.py --agent dqn --env CartPole-v1 --seeds 100-119 > scratch/store100.log 2>&1
echo finished >> scratch/store100.log
./scratch/screen.sh fresh400 400-419
echo finished >> scratch/fresh400.log
