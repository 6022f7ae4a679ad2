./scratch/screen.sh l75b128 210,217,218,303,313,204 --set steps=75000 --set eval_every=15000 --set batch_size=128 --set 'lr=linear(2.3e-3, 2.3e-4, 75000)'
