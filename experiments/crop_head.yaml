# experiments/crop_head_probe.py: the default model's mask head on crops about the target of rendered
# scenes (rendered_scenes.zoom: each view's square of 1.6-3.2 times the box about the target).
# at commit 9ba13ae (the zoom option was removed after the probe): circlat train --config experiments/crop_head.yaml --set coil.src=COIL20_DIR (26 min on 2 cores)
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5
init_from: models/circlat_robust.pt
train_only: mask
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true, verify_fourier_mellin: true, verify_window: true}
loss: {lambda_mask: 1.0, lambda_geom: 0.1, temperature: 0.1}
perturb: train
textures: {procedural: 64, structured: 96, scenes: 160, extra_photos: true, recoloured: 3}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.3}
rendered_scenes: {src: runs/scenes_train8k, share: 0.5, zoom: [1.6, 3.2]}
every_rot: 1
batch_size: 48
lr: 0.0005
lr_schedule: cosine
steps: 5000
seed: 27
threads: 2
out: runs/zoom_a/model.pt
ckpt_every: 100
eval_every: 500
