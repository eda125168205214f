# A tried stage 6a, not shipped (models/README.md: robot E_pi 0.0395 against 0.0419, the centre errors
# unchanged): the mask head alone (train_only: mask), from stage 5a's head, with the centre and
# radius terms weighted 5x (lambda_geom 0.5 against 0.1) and 320 cluttered scenes (against 160).
# Why: on robot-level pairs of unseen COIL-20 objects the error follows the grid's centre, not the
# mask's shape: the shipped model's own mask with the true centre and radius gives a mean pi-folded
# error of 1.2 deg (0.5 % of pairs over 10 deg) against 6.6 deg (13.8 %) with its own placement, and
# the true mask moved 2 px off its centre already costs 6.3 deg (12 % over 10 deg).
# 2000 steps of 48 pairs, lr 5e-4 cosine, 38 min on 2 cores (AMD EPYC, with other work beside it).
# Train: circlat train --config configs/robust_n5_mask_centre.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_n5_mask_scenes/model.pt   # stage 5a
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.5, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 320}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.0005
lr_schedule: cosine
steps: 2000
seed: 8
threads: 2
out: runs/robust_n5_mask_centre/model.pt
ckpt_every: 100
eval_every: 250
