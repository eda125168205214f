# Stage 4 of the default model: the polar stack (and the decoder) on the masks that the stage-3 mask
# head predicts, the head itself frozen (train_only: polar). Stage 3 trained the head with the polar
# stack frozen from stage 2, whose head was a different one (IoU 0.66 against 0.82 on unseen real
# objects): the polar stack never saw the errors of the head it now serves with. Short and at a low
# learning rate: a fine-tune, not a new model. 800 steps of 48 pairs, about 2.4 s a step alone on 2
# cores (Intel Xeon 2.0 GHz), 32 min. The default since 2026-12-16 (models/README.md).
# Train: circlat train --config train_configs/robust_n5_polar.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_n5_mask/model.pt   # stage 3 (its export was the default until 2026-12-16)
train_only: polar
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1, lambda_mask: 1.0}
perturb: train
textures: {procedural: 64, structured: 96}   # stage 3's texture bank (none is a bench texture)
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.0005
lr_schedule: cosine
steps: 800
seed: 3
threads: 2
out: runs/robust_n5_polar/model.pt
ckpt_every: 100
eval_every: 200
