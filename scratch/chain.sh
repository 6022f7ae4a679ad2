cd /work/h-cart
while ! grep -q finished scratch/l75b128.log; do sleep 5; done
C="--set steps=75000 --set eval_every=15000 --set batch_size=128 --set lr=linear(2.3e-3,2.3e-4,75000)"
./scratch/screen.sh l75b128 200-203,205-209,211-216,219,300-302,304-312,314-319 --set steps=75000 --set eval_every=15000 --set batch_size=128 --set 'lr=linear(2.3e-3, 2.3e-4, 75000)'
echo finished2 >> scratch/l75b128.log
./scratch/screen.sh fresh400 400-419
echo finished >> scratch/fresh400.log
