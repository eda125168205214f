# Side views from synthetic scans only (issue 15, "trained on synthetic only"): the front camera N1
# (10 degrees elevation) of the synthetic APC-layout turntable, rendered at COIL-20's own 72 poses
# (5-degree steps) in grey, so the model is one latent shift per COIL-20 pose step and fine-tunes on
# COIL-20 as it is (train_configs/coil20_turntable_ft.yaml). The rotation is out of plane: a learned latent.
# Data: circlat data synth-scans runs/scans72_side --objects 80 --cameras 1,3 --poses 72 --seed 0
#       circlat data apc-proc runs/scans72_side runs/apc72 --camera N1,N3 --n-test 20
# Train: circlat train --config train_configs/synth_n1_side.yaml
data: runs/apc72/N1
fold: 0
label: N1-side
val_objects: 5
model: {preset: fast, R: 72, image_size: 64, channels: 1, width: 32, hidden: 256}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1}
every_rot: 1
batch_size: 64
lr: 0.001
lr_schedule: cosine
steps: 1500
augment: {translate: 0.04, jitter: 0.15}
seed: 0
threads: 1
out: runs/n1_side/model.pt
ckpt_every: 250
eval_every: 250
