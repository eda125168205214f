# Stage 5b of the default model (stage 5 is the default since 2026-12-17), after stage 5a
# (train_configs/robust_n5_mask_scenes.yaml): the polar stack (and the decoder) on the masks that the new mask
# head predicts, the head frozen (train_only: polar), as stage 4 did for stage 3's head, on the same bank
# with cluttered scenes. 800 steps of 48 pairs, lr 5e-4 cosine, 17 min alone on 2 cores (AMD EPYC).
# Train: circlat train --config train_configs/robust_n5_polar_scenes.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_n5_mask_scenes/model.pt
train_only: polar
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1, lambda_mask: 1.0}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.0005
lr_schedule: cosine
steps: 800
seed: 6
threads: 2
out: runs/robust_n5_polar_scenes/model.pt
ckpt_every: 100
eval_every: 200
