# Stage 10a (a trial, 2026-12-20 late): the stage-8 mask head alone (train_only: mask), continued from
# models/circlat_robust.pt for 2000 steps, lr 5e-4 cosine, on the photographs only: stage 8a's bank
# without its procedural and structured textures (the 16 training photographs, three recoloured copies
# of each, and 160 cluttered scenes drawn from them). Why: on the bench's "robot backgrounds" family
# the synthetic test objects meet the goal on the three test textures and miss it tenfold on the two
# photographs of things (models/README.md, "Where the synthetic gap lies"); this spends the head's
# training on backgrounds of things alone.
# Result (2026-12-20): measured under stage 8's polar stack, not kept: both settings better on the two
# photographs of things (0.110 / 0.097 -> 0.061 / 0.076), worse on the three textures (0.002-0.004 ->
# 0.004-0.005), unseen COIL-20 a tie (models/README.md, "Stage 10").
# Train: circlat train --config configs/robust_n5_mask_stage10.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: models/circlat_robust.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true, verify_agreement: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 0, structured: 0, scenes: 160, extra_photos: true, recoloured: 3}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
every_rot: 1
batch_size: 48
lr: 0.0005
lr_schedule: cosine
steps: 2000
seed: 18
threads: 2
out: runs/stage10a/model.pt
ckpt_every: 100
eval_every: 500
