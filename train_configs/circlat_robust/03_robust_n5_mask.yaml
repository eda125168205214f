# Stage 3 of the default model: the mask head alone, wider (32 channels) and trained afresh on
# segmentation (model.mask_loss: cross-entropy + Dice + centre/radius), every other weight frozen from
# stage 2. The true mask placed inside the stage-2 model takes its robot-level error on unseen COIL-20
# objects from E_pi 0.16 to 0.0003 (scripts/teacher_probe.py): finding the object is the whole gap.
# Train: circlat train --config train_configs/robust_n5_mask.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_n5_stage2/model.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96}   # more backgrounds than stages 1-2 (none is a bench texture)
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.003
lr_schedule: cosine
steps: 4000
seed: 2
threads: 2
out: runs/robust_n5_mask/model.pt
ckpt_every: 250
eval_every: 500
