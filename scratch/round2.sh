S=303,305,306,312,313
./scratch/screen.sh lrdecay $S --set 'lr=linear(2.3e-3, 2.3e-4, 50000)'
./scratch/screen.sh eps12k $S --set 'epsilon=linear(1.0, 0.02, 12000)'
