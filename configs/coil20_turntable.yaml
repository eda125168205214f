# Real side views (issue 15): COIL-20's own 72 turntable poses (5-degree steps, camera beside the
# turntable: the rotation is out of plane), leave-objects-out, 4 folds of 5 objects (fold k: --set fold=k).
# The latent is learned (no in-plane equivariance applies): BatchNorm conv encoder + shift consistency.
# Data: circlat data coil-proc ../shared/data/coil-20 runs/coil20-turntable --turntable
data: runs/coil20-turntable
fold: 0
val_objects: 2        # held out of the 15 training objects; the 5 test objects are never seen
model: {preset: fast, R: 72, image_size: 64, width: 32, hidden: 256}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1}
every_rot: 1
batch_size: 64
lr: 0.001
lr_schedule: cosine
steps: 1500
augment: {translate: 0.04, jitter: 0.15}
seed: 0
threads: 1
out: runs/coil20_turntable/fold0.pt
ckpt_every: 250
eval_every: 250
