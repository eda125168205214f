# Step 13: the mask head alone (train_only: mask), continued from step 12's export for 2000 steps, lr 5e-4
# cosine, half of each batch rendered table-top scenes (`circlat data scenes runs/scenes_train --scenes
# 3000 --seed 100 --split train --families procedural,structured,photo`: the training meshes, never
# pybullet's own textures, which the sealed scenes test holds out), the whole frame and the target's mask.
# Why: on rendered scenes the model given the true mask is at E_pi 0.013-0.017 but 0.20-0.21 on the whole
# frame; the head had never seen a table-top scene, small targets or distractors of the same kind.
# Train: circlat train --config configs/circlat_robust/13_robust_n5_mask_rendered.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: runs/stage8.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160, extra_photos: true, recoloured: 3}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
rendered_scenes: {src: runs/scenes_train8k, share: 0.4}
every_rot: 1
batch_size: 48
lr: 0.0005
lr_schedule: cosine
steps: 6000
seed: 17
threads: 2
out: runs/stage10a/model.pt
ckpt_every: 100
eval_every: 500
