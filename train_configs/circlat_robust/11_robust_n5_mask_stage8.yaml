# Stage 8a: the mask head alone (train_only: mask), continued from the stage-7 default (runs/stage7.pt =
# models/circlat_robust.pt of commit a3fc325) for 2500 steps, lr 7e-4 cosine, on a wider training bank:
# stage 7a's recipe plus the two photographs of things in data.textures.EXTRA_TRAIN_TEXTURES and three
# recoloured copies of every training photograph (data.textures.recoloured: hue turned, grey ones tinted,
# every other copy inverted). Why: on the synthetic test objects a quarter of the robot-level pairs have a
# view whose mask IoU is under 0.5, and they carry 62 % of the error; in those views the head takes a
# part of the test photograph for the object (a spoon, a cup's handle or rim, the rocket's gantry).
# The stage-7 file: git show a3fc325:models/circlat_robust.pt > runs/stage7.pt
# Train: circlat train --config train_configs/robust_n5_mask_stage8.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/stage7.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160, extra_photos: true, recoloured: 3}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
every_rot: 1
batch_size: 48
lr: 0.0007
lr_schedule: cosine
steps: 2500
seed: 15
threads: 2
out: runs/stage8a/model.pt
ckpt_every: 100
eval_every: 500
