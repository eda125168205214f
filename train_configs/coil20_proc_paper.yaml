# COIL-proc protocol on COIL-20, the paper's model: section 6.1 encoder/decoder (`paper` preset, no
# BatchNorm as in the paper's Keras model), eq. 6 only (lambda_1 = lambda_2 = 0.5), R = 72, every_rot 4,
# Adam 1e-3. One deviation for a CPU budget: 64 px input instead of 128. Reconstructed (not in the
# paper text): kernel sizes, pools and dense widths, fitted to its 3.8 M parameters at 128 px. The paper
# ran 500 epochs; the step budget here is far less. Without BatchNorm the dense encoder collapsed to a
# constant latent under Adam 1e-3 in our runs; `--set model.batchnorm=true` is "paper architecture +
# BatchNorm" (the rows so labelled in docs/benchmarks.md).
data: runs/coil20-proc
fold: 0
model: {preset: paper, R: 72, image_size: 64, batchnorm: false}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 0.0}
every_rot: 4
batch_size: 32
lr: 0.001
lr_schedule: constant
steps: 100000
max_minutes: 1.5
eval_every: 200
ckpt_every: 200
out: runs/coil20/paper_fold0.pt
