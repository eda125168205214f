# Front camera (N1): synthetic APC-layout scans, the rotation out of plane (a learned latent).
# Data: circlat data synth-scans runs/scans80 --objects 80 --cameras 1,5 --seed 0
#       circlat data apc-proc runs/scans80 runs/apc80 --camera N1,N5 --n-test 20
data: runs/apc80/N1
fold: 0
label: N1
model: {preset: fast, R: 120, image_size: 64, width: 32, hidden: 256}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1}
every_rot: 2          # the paper's APC-proc subsampling (factor 1/2)
batch_size: 64
lr: 0.001
lr_schedule: cosine
steps: 3000
max_minutes: 20
augment: {translate: 0.04, jitter: 0.15}
seed: 0
out: runs/n1/model.pt
ckpt_every: 250
eval_every: 250
