# Real side views, synthetic then fine-tuned (issue 15): configs/coil20_turntable.yaml started from the
# synthetic front-camera model (configs/synth_n1_side.yaml: same architecture, R = 72, grey), half the
# steps at half the learning rate. Leave-objects-out, 4 folds of 5 objects (fold k: --set fold=k).
# Train: circlat train --config configs/coil20_turntable_ft.yaml --set fold=K --set out=runs/coil20_turntable_ft/foldK.pt
data: runs/coil20-turntable
fold: 0
val_objects: 2        # held out of the 15 training objects; the 5 test objects are never seen
init_from: runs/n1_side/model.pt
model: {preset: fast, R: 72, image_size: 64, channels: 1, width: 32, hidden: 256}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1}
every_rot: 1
batch_size: 64
lr: 0.0005
lr_schedule: cosine
steps: 750
augment: {translate: 0.04, jitter: 0.15}
seed: 0
threads: 1
out: runs/coil20_turntable_ft/fold0.pt
ckpt_every: 250
eval_every: 250
