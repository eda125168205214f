# Stage 9b, after stage 9a (configs/robust_n5_mask_stage9.yaml): the polar stack (and the decoder) on the
# masks of the refined 9a head, the head and its refiner frozen (train_only: polar), as stage 8b
# (configs/robust_n5_polar_stage8.yaml) did for 8a's head: 800 steps of 48 pairs, lr 5e-4 cosine, 8a's bank.
# Result (2026-12-20): trained and measured, not shipped: one pass better on the synthetic test objects,
# with mask_rotations:=4 verify_candidates:=6 within the seeds' spread of stage 8, a worse confidence, 2.6 ms more a pair
# (models/README.md, "Stage 9").
# Train: circlat train --config configs/robust_n5_polar_stage9.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/stage9a/model.pt
train_only: polar
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, mask_refine: 16, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1, lambda_mask: 1.0}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160, extra_photos: true, recoloured: 3}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
every_rot: 1
batch_size: 48
lr: 0.0005
lr_schedule: cosine
steps: 800
seed: 17
threads: 2
out: runs/stage9b/model.pt
ckpt_every: 100
eval_every: 200
