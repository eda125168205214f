# Stage 4 of the default model: stage 3 (configs/robust_n5_mask.yaml) trained on, the mask head alone
# again (its loss was still falling at the end of stage 3), lr 1e-3 cosine, a new seed (new pairs).
# Train: circlat train --config configs/robust_n5_mask2.yaml --set coil.src=COIL20_DIR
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
lr: 0.001
lr_schedule: cosine
steps: 4000
seed: 3
threads: 2
out: runs/robust_n5_mask2/model.pt
ckpt_every: 250
eval_every: 500
