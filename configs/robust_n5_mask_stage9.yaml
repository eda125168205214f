# Stage 9a: the stage-8 mask head (models/circlat_robust.pt of commit 46620e6) refined by a U-Net
# (model.mask_refine: 16, model.UNetRefiner: the image and the head's logits -> a correction of them,
# starting at zero, so the stage starts as stage 8), head and refiner trained together (train_only: mask)
# on stage 8a's bank, the polar stack frozen. Why: on the synthetic test objects, with both verification
# settings, the pairs whose worse view's mask IoU is under 0.7 (152 of 400) carry 85 % of the error
# (scripts/verify_probe.py --poseset), and the head (47 k parameters, every layer at half the input's
# resolution) fits even its training objects on training photographs only to IoU 0.8: capacity, not data.
# The refiner runs most of its layers at 1/4 and 1/8 of the input (191 k parameters with the head, about
# 0.7 ms more an image at batch 1).
# Result (2026-12-20): trained and measured, not shipped: one pass better on the synthetic test objects,
# with mask_rotations:=4 verify_candidates:=6 within the seeds' spread of stage 8, a worse confidence, 2.6 ms more a pair
# (models/README.md, "Stage 9").
# Train: circlat train --config configs/robust_n5_mask_stage9.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: models/circlat_robust.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, mask_refine: 16, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160, extra_photos: true, recoloured: 3}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
every_rot: 1
batch_size: 48
lr: 0.001
lr_schedule: cosine
steps: 3000
seed: 16
threads: 2
out: runs/stage9a/model.pt
ckpt_every: 100
eval_every: 500
