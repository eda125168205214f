# COIL-proc protocol (section 5.1) on the real COIL-20 images we have (20 objects, grey), 4 folds by
# object, our default model. Fold k: --set fold=k (k = 0..3). Results: docs/benchmarks.md (Table 1).
# Data: circlat data coil-proc COIL20_DIR runs/coil20-proc
data: runs/coil20-proc
fold: 0
model: {preset: polar, R: 72, image_size: 64, width: 16, hidden: 256}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1}
every_rot: 4          # the paper's subsampling on COIL-proc (factor 1/4)
batch_size: 64
lr: 0.002
steps: 100000
max_minutes: 1.5
augment: {jitter: 0.15}
eval_every: 200
ckpt_every: 200
out: runs/coil20/ours_fold0.pt
