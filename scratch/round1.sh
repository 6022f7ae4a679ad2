S=204,217
./scratch/screen.sh base $S
./scratch/screen.sh lrdecay $S --set 'lr=linear(2.3e-3, 2.3e-4, 50000)'
./scratch/screen.sh s75k $S --set steps=75000 --set eval_every=15000
./scratch/screen.sh b128 $S --set batch_size=128
./scratch/screen.sh eps12k $S --set 'epsilon=linear(1.0, 0.02, 12000)'
