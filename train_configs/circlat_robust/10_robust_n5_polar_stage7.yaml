# Stage 7b of the default model (the default since 2026-12-18, evening), after stage 7a (train_configs/robust_n5_mask_stage7.yaml): the
# polar stack (and the decoder) on the masks of the 7a head, the head frozen (train_only: polar), as stage 6b
# (train_configs/robust_n5_polar_stage6.yaml) did for 6a's head: 800 steps of 48 pairs, lr 5e-4 cosine.
# 13 min alone on 2 cores (AMD EPYC); validation E_pi 0.032 -> 0.034. Then: circlat export --checkpoint
# runs/stage7b/model.pt --out models/circlat_robust.pt
# Train: circlat train --config train_configs/robust_n5_polar_stage7.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/stage7a/model.pt
train_only: polar
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1, lambda_mask: 1.0}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
every_rot: 1
batch_size: 48
lr: 0.0005
lr_schedule: cosine
steps: 800
seed: 14
threads: 2
out: runs/stage7b/model.pt
ckpt_every: 100
eval_every: 200
