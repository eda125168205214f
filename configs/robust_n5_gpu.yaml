# The default model's stage 1 sized for about one GPU hour (not measured: no GPU was available to this
# project; on 2 CPU cores stage 1 runs ~1 step/s at batch 48). Same data, model, losses and
# perturbations as configs/robust_n5.yaml (and the wider mask head of stage 3), 5x the batch and 8x
# the steps. The pairs are rendered on the CPU and moved to the GPU: at batch 256 the rendering, not
# the model, may set the pace (not measured).
# One GPU:   circlat train --config configs/robust_n5_gpu.yaml
# Four GPUs: torchrun --standalone --nproc_per_node 4 -m ros2_circlat.cli train --config configs/robust_n5_gpu.yaml
#            (batch_size is per rank: 4 x 256 pairs per step; halve steps for the same number of pairs seen)
data: runs/apc80/N5
fold: 0
label: N5-robust-gpu
val_objects: 5
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 32, polar_extent: 2.0, batchnorm: true}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1, lambda_mask: 1.0}
perturb: train
textures: {procedural: 64, structured: 96}
sources: {pad: 1.6, inplane: true, pose_sign: auto}
coil: {src: ../shared/data/coil-20, objects: "1-10", share: 0.4}
every_rot: 1
teacher: [0.25, 0.5]
batch_size: 256
lr: 0.003
lr_schedule: cosine
steps: 20000
seed: 0
device: cuda
precision: bf16
out: runs/robust_n5_gpu/model.pt
ckpt_every: 1000
eval_every: 1000
