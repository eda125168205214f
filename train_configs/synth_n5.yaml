# The shipped default model: overhead camera (N5-like), synthetic APC-layout scans.
# Data:  circlat data synth-scans runs/scans80 --objects 80 --cameras 1,5 --seed 0
#        circlat data apc-proc runs/scans80 runs/apc80 --camera N1,N5 --n-test 20
# Train: circlat train --config train_configs/synth_n5.yaml
data: runs/apc80/N5
fold: 0
label: N5
model: {preset: polar, R: 120, image_size: 64, width: 16, hidden: 256}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1}
every_rot: 2          # the paper's APC-proc subsampling (factor 1/2)
batch_size: 64
lr: 0.002
lr_schedule: cosine
steps: 1500
max_minutes: 15
augment: {translate: 0.0, jitter: 0.15}
seed: 0
out: runs/n5/model.pt
ckpt_every: 250
eval_every: 250
