# COIL-proc, paper-faithful: the section 6.1 encoder/decoder (about 3.8 M parameters at 128 px),
# eq. 6 only (lambda_1 = lambda_2 = 0.5), R = 72, every_rot 4, Adam 1e-3, 500 epochs in the paper.
# No BatchNorm, as the paper's Keras model (it collapsed to a constant latent under Adam 1e-3 in our
# runs; `--set model.batchnorm=true` is "paper architecture + BatchNorm"). Reconstructed, not in the
# paper text: kernel sizes, pools and dense widths, fitted to the 3.8 M parameter count.
data: runs/coil-proc
fold: 0
model: {preset: paper, R: 72, image_size: 128, batchnorm: false}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 0.0}
every_rot: 4
batch_size: 32
lr: 0.001
lr_schedule: constant
steps: 20000
out: runs/coil-paper/model.pt
