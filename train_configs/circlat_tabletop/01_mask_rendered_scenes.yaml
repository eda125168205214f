# models/circlat_tabletop.pt, step 1 of 2: the default model's mask head (train_only: mask) trained on,
# 6000 steps of 48, lr 5e-4 cosine (27 min on 2 cores), 40 % of each batch rendered table-top scenes:
# `circlat data scenes runs/scenes_train8k --scenes 8000 --seed 100 --split train --families
# procedural,structured,photo` (the training meshes; never pybullet's own textures, which the sealed
# scenes test holds out), the whole frame and the target's mask; the rest the default's own bank.
# Train: circlat train --config train_configs/circlat_tabletop/01_mask_rendered_scenes.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: models/circlat_robust.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160, extra_photos: true, recoloured: 3}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
rendered_scenes: {src: runs/scenes_train8k, share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.0005
lr_schedule: cosine
steps: 6000
seed: 17
threads: 2
out: runs/tabletop_a/model.pt
ckpt_every: 100
eval_every: 500
