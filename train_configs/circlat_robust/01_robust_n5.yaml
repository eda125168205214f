# The default model: object-centred polar encoder, trained with every image perturbed on its own.
# Data:  circlat data synth-scans runs/scans80 --objects 80 --cameras 5 --poses 120 --seed 0
#        circlat data apc-proc runs/scans80 runs/apc80 --camera N5 --n-test 20
# Train: circlat train --config train_configs/robust_n5.yaml      (25 min on 2 CPU cores), then
#        circlat train --config train_configs/robust_n5_stage2.yaml --set coil.src=COIL20_DIR
data: runs/apc80/N5
fold: 0
label: N5-robust
val_objects: 5        # held out of the 60 training objects; the 20 test objects are never seen
model: {preset: centred, R: 120, image_size: 64, width: 16, hidden: 256, mask_width: 24, polar_extent: 2.0}
loss: {lambda_1: 0.5, lambda_2: 0.5, lambda_shift: 1.0, temperature: 0.1, lambda_mask: 1.0}
perturb: train        # data/perturb.py TRAIN: offset 15 %, scale 25 %, light, white balance, noise, blur,
                      # training textures / flat colours, 2 distractors, occlusion up to 20 %, grey 30 %
sources: {pad: 1.6, inplane: true, pose_sign: auto}
every_rot: 1
teacher: [0.25, 0.5]  # true masks place the polar grid for the first 25 % of training, fading out by 50 %
batch_size: 48
lr: 0.002
lr_schedule: cosine
steps: 2600          # the length of the cosine schedule (and of the teacher fade) ...
stop_after: 1400     # ... of which stage 1 runs the first 1400 steps; stage 2 takes over
# (the shipped run budgeted 45 min of wall time instead, which ran 3 % ahead of the step count)
seed: 0
threads: 2
out: runs/robust_n5/model.pt
ckpt_every: 200
eval_every: 200
