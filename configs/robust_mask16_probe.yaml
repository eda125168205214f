# Experiment (2026-12-18, issue 12's speed): stage 5a with a mask head of width 16 (a quarter of the
# width-32 head's convolution work), trained afresh from stage 5's weights (init_from gives a fresh head
# when only mask_width differs). Stopped at step 750 of 1000: val E_pi 0.144 against 0.020 at the same
# step for the shipped head's stage 5a (which started from a trained head): not competitive at this
# budget (models/README.md "Speed").
# Train: circlat train --config configs/robust_mask16_probe.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_n5_polar_scenes/model.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 16, polar_extent: 2.0, batchnorm: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.001
lr_schedule: cosine
steps: 1000
seed: 5
threads: 2
out: runs/robust_fast_mask16/model.pt
ckpt_every: 100
eval_every: 250
