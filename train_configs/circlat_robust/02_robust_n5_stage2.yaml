# Stage 2 of the default model: stage 1 (train_configs/robust_n5.yaml) plus real grey photographs.
# The 60 synthetic training objects are joined by COIL-20 objects 1-10 turned in-plane (40 % of every
# batch); COIL-20 objects 11-20 and the 20 synthetic test objects stay unseen for the benchmarks.
# Train: circlat train --config train_configs/robust_n5_stage2.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_n5/model.pt
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 24, polar_extent: 2.0}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1, lambda_mask: 1.0}
perturb: train
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.001
lr_schedule: cosine
steps: 2000         # 35 min on 2 CPU cores
seed: 1
threads: 2
out: runs/robust_n5_stage2/model.pt
ckpt_every: 200
eval_every: 200
