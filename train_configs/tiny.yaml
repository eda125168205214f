# Smoke-size run on the built-in procedural shapes (seconds on a laptop CPU).
data: procedural
procedural: {n_objects: 12, poses: 36, size: 32, seed: 0, k_folds: 4}
fold: 0
model: {preset: fast, image_size: 32, width: 16, hidden: 128}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1}
every_rot: 1
batch_size: 32
lr: 0.002
steps: 300
eval_every: 100
ckpt_every: 300
out: runs/tiny/model.pt
