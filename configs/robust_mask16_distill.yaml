# Issue 12's speed: the shipped default's mask head (width 32, about 40 % of the encoder's time) distilled
# into one of width 16 (a quarter of its convolution work). The mask head alone (train_only: mask) from
# stage 5 (the shipped weights' training checkpoint), starting from the width-32 head's 16 channels of
# largest BatchNorm scale in each layer (mask_init: prune), trained on the true masks and on the width-32
# head's own masks (loss.lambda_distill: its probabilities, centre and radius), on stage 5's bank with
# cluttered scenes. The polar stack stays the shipped one, trained on the width-32 head's masks: the
# narrow head learns to place the grid where that head does. (A fresh width-16 head trained on the true
# masks alone, configs/robust_mask16_probe.yaml, was at val E_pi 0.144 after 750 steps.)
# Train: circlat train --config configs/robust_mask16_distill.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/robust_n5_polar_scenes/model.pt
train_only: mask
mask_init: prune
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 16, polar_extent: 2.0, batchnorm: true}
loss: {lambda_mask: 0.5, lambda_geom: 0.1, lambda_distill: 1.0, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.001
lr_schedule: cosine
steps: 1500
seed: 7
threads: 2
out: runs/robust_mask16_distill/model.pt
ckpt_every: 100
eval_every: 250
