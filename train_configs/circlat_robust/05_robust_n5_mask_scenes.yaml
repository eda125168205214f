# Stage 5a of the default model: the mask head alone (train_only: mask), from stage 4, on backgrounds that hold
# other objects: the texture bank of stage 3 plus 160 cluttered scenes of training objects
# (data.perturb.scene_backgrounds; the synthetic training objects and COIL-20 objects 1-10, half each).
# Why: unseen objects on the training bank's textures score robot-level E_pi 0.0075, on its 14
# photographs alone 0.058 and on the bench's photographs 0.017-0.109 (coffee, rocket the worst): the
# mask head takes the object-like parts of a photograph (a spoon, a cup's rim, a gantry) for the object.
# 1500 steps of 48 pairs, lr 1e-3 cosine, 17 min alone on 2 cores (AMD EPYC, 2026-12-17).
# Train: circlat train --config train_configs/robust_n5_mask_scenes.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_n5_polar/model.pt   # stage 4 (the shipped run started from its export: git show 686e970:models/circlat_robust.pt)
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.001
lr_schedule: cosine
steps: 1500
seed: 5
threads: 2
out: runs/robust_n5_mask_scenes/model.pt
ckpt_every: 100
eval_every: 250
