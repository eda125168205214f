# Stage 6a of the default model (the default since 2026-12-18): the mask head alone (train_only: mask), continued
# from stage 5 (the shipped file until then) for 2500 more steps on the same bank with cluttered scenes, the
# synthetic training objects' share raised (COIL-20 1-10 at 0.3 instead of 0.4).
# Why: on the synthetic test objects at the robot level the polar stack is at E_pi 0.003 given each view's
# true mask and at 0.18 given its own (python3 scripts/segmentation_probe.py models/circlat_robust.pt
# --poseset runs/apc80/N5): the head's IoU there was 0.79 even on training objects and training textures,
# still fitting, not generalising. 2500 steps of 48 pairs, lr 1e-3 cosine, 36 min alone on 2 cores (AMD EPYC).
# The stage-5 file: git show 5154526:models/circlat_robust.pt > runs/robust_stage5.pt
# Train: circlat train --config train_configs/robust_n5_mask_stage6.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_stage5.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
every_rot: 1
batch_size: 48
lr: 0.001
lr_schedule: cosine
steps: 2500
seed: 11
threads: 2
out: runs/stage6a/model.pt
ckpt_every: 100
eval_every: 250
