# The shipped narrow model's CPU recipe: ~90 minutes on 2 cores.
model: {preset: luo9n}
data:
  train: [/work/data/render]      # every scene folder below (bin, flying, rooms mixed)
  val_fraction: 0.05
  crop_height: 48
  crop_width: 64
  max_disp: 128
  augment: {gain: 0.2, bias: 0.1, gamma: 0.3, noise: 0.02, blur_prob: 0.2, vflip_prob: 0.5}
optim: {name: adam, lr: 0.002, schedule: cosine, warmup_steps: 200, min_lr_ratio: 0.02}
val:
  every: 1500
  datasets: [/work/shared/data/stereo/middlebury2001, /work/shared/data/stereo/middlebury2003_quarter, /work/shared/data/stereo/middlebury2005_third]
  max_rendered: 8
  sgm: true
  sgm_p1: 1.0
  sgm_p2: 8.0
steps: 12000
batch_size: 8
seed: 0
out_dir: runs/luo9n-cpu
checkpoint_every: 500
log_every: 50
threads: 2
max_minutes: 100
