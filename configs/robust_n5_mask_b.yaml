# Stage 3b of the default model: the stage-3 mask head trained on (lr 1.5e-3, cosine, 4000 more steps,
# new seed); every other weight frozen. Train: circlat train --config configs/robust_n5_mask_b.yaml
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_n5_mask/model.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96}   # more backgrounds than stages 1-2 (none is a bench texture)
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.0015
lr_schedule: cosine
steps: 4000
seed: 3
threads: 2
out: runs/robust_n5_mask_b/model.pt
ckpt_every: 250
eval_every: 500
