# Stage 1 of the census-input slim net (luo9c, shipped as stage 2 on top of it): from scratch, 2500 steps,
# luo9s-cpu's recipe and data on a 3x3 soft census of the input (rapnet.nets.luo.SoftCensus, sigma 0.02) and its
# first two convolutions 1x1 (receptive field 7): the train/levers/luo9s-census-hard3-rf7.yaml run (rapnet/weights/MODEL_CARD.md).
model: {preset: luo9c}
data:
  train: [data/proclib, data/procedural, data/render/flying, data/render/rooms, data/render/bin]
  weights: [2.0, 0.5, 0.5, 0.5, 0.5]
  val_fraction: 0.0
  crop_height: 48
  crop_width: 64
  max_disp: 128
  max_scenes: 500
  rescan_every: 0
  augment: {gain: 0.2, bias: 0.1, gamma: 0.3, noise: 0.02, blur_prob: 0.2, vflip_prob: 0.5, vshift: 1.5, occlude_prob: 0.3}
optim: {name: adam, lr: 0.002, schedule: cosine, warmup_steps: 200, min_lr_ratio: 0.02}
val:
  every: 2500
  datasets: [../shared/data/stereo/middlebury2001, ../shared/data/stereo/middlebury2003_quarter, ../shared/data/stereo/middlebury2005_third]
  rendered: [data/render/val_flying, data/render/val_rooms, data/render/val_bin]
  max_rendered: 3
  sgm: true
  sgm_p1: 1.0
  sgm_p2: 8.0
steps: 2500
batch_size: 8
seed: 1
out_dir: runs/luo9c-cpu
checkpoint_every: 250
keep_checkpoints: 4
log_every: 50
threads: 1
max_minutes: 90
