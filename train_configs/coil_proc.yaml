# COIL-proc (paper section 5.1), our default model. Fold k: --set fold=k (k = 0..3).
# Data: circlat data coil-proc COIL_DIR runs/coil-proc
data: runs/coil-proc
fold: 0
model: {preset: polar, R: 72, image_size: 64, width: 16, hidden: 256}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1}
every_rot: 4          # the paper's subsampling on COIL-proc (factor 1/4)
batch_size: 64
lr: 0.002
steps: 1000
max_minutes: 10
augment: {jitter: 0.15}
out: runs/coil/model.pt
