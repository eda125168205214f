# Stage 7a of the default model (the default since 2026-12-18, evening): the mask head alone (train_only: mask), continued from the
# stage-6 default (runs/stage6.pt) for 3000 more steps, lr 7e-4 cosine, otherwise as stage 6a
# (train_configs/robust_n5_mask_stage6.yaml). Why: stage 6a's 2500 steps raised the head's IoU on the synthetic
# test objects 0.717 -> 0.749 and on the synthetic *training* objects only 0.789 -> 0.806: still
# underfitting, and the head is what keeps the synthetic robot level at E_pi 0.079 (0.003 with true masks).
# 3000 steps of 48 pairs, 33 min alone on 2 cores (AMD EPYC); validation E_pi 0.016-0.027 throughout (noisy).
# The stage-6 file: git show 591fad2:models/circlat_robust.pt > runs/stage6.pt
# Train: circlat train --config train_configs/robust_n5_mask_stage7.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/stage6.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
every_rot: 1
batch_size: 48
lr: 0.0007
lr_schedule: cosine
steps: 3000
seed: 13
threads: 2
out: runs/stage7a/model.pt
ckpt_every: 100
eval_every: 250
