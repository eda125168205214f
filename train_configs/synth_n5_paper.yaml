# Paper-faithful control for `circlat bench robustness`: the paper preset (section 6.1 architecture,
# no BatchNorm, as the paper's Keras model), eq. 6 only, clean pairs of the pose set, as in the paper.
# Kernel sizes, pools and dense widths are reconstructed (fitted to the paper's 3.8 M parameters at
# 128 px); 3400 steps of 48 pairs here (the default model's two stages together) against the paper's 500 epochs.
# Train: circlat train --config train_configs/synth_n5_paper.yaml
data: runs/apc80/N5
fold: 0
label: N5-paper
val_objects: 5
model: {preset: paper, R: 120, image_size: 64, batchnorm: false, paper_dense: [448, 128]}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 0.0}
every_rot: 2          # the paper's APC-proc subsampling
batch_size: 48
lr: 0.001
lr_schedule: cosine
steps: 3400
seed: 0
threads: 2
out: runs/paper_n5/model.pt
ckpt_every: 1000
eval_every: 1000
