# Stage 1 of the shipped narrow model (luo9n) on CPU; stage 2 is luo9n-finetune-cpu.yaml.
# Data: the renders and procedural pairs that README.md's "Training data" commands write
# (data/render/{flying,rooms,bin,val_*}, data/procedural), read relative to the working
# directory; `rapnet train --data DIR ...` trains on other folders. Validation also reads the
# Middlebury development set at ../shared/data/stereo. How long it took: rapnet/weights/MODEL_CARD.md.
model: {preset: luo9n}
data:
  train: [data/render/flying, data/render/rooms, data/render/bin, data/procedural]
  weights: [1.0, 1.0, 1.0, 0.5]
  val_fraction: 0.0            # the renderer writes separate val_* folders
  crop_height: 48
  crop_width: 64
  max_disp: 128
  max_scenes: 600
  rescan_every: 250            # pick up scenes rendered while training
  augment: {gain: 0.2, bias: 0.1, gamma: 0.3, noise: 0.02, blur_prob: 0.2, vflip_prob: 0.5}
optim: {name: adam, lr: 0.002, schedule: cosine, warmup_steps: 200, min_lr_ratio: 0.02}
val:
  every: 1000
  datasets: [../shared/data/stereo/middlebury2001, ../shared/data/stereo/middlebury2003_quarter, ../shared/data/stereo/middlebury2005_third]
  rendered: [data/render/val_flying, data/render/val_rooms, data/render/val_bin]
  max_rendered: 6
  sgm: true
  sgm_p1: 1.0
  sgm_p2: 8.0
steps: 2500
batch_size: 8
seed: 0
out_dir: runs/luo9n-cpu
checkpoint_every: 250
keep_checkpoints: 4
log_every: 50
threads: 2
max_minutes: 95
