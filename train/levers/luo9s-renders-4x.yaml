# Lever: the shipped luo9s (stage 4) fine-tuned 1000 more steps on the stage-4 mix with
# four times the flying and rooms renders (1200 each, seeds 11 / 12) at the same steps; luo9s-renders-4x.yaml and luo9s-renders-control4x.yaml differ in data.max_scenes only.
# Renders: rapnet render --family flying --count 1200 --out data/render6/flying --seed 11 --lean
#          rapnet render --family rooms --count 1200 --out data/render6/rooms --seed 12 --lean
model: {preset: luo9s, init: rapnet/weights/luo9s.safetensors}
data:
  train: [data/proclib, data/procedural, data/render6/flying, data/render6/rooms, data/render/bin, data/procfaint]
  weights: [2.0, 0.5, 0.5, 0.5, 0.5, 6.0]
  val_fraction: 0.0
  crop_height: 48
  crop_width: 64
  max_disp: 128
  max_scenes: [300, 300, 1200, 1200, 300, 300]
  rescan_every: 0
  augment: {gain: 0.2, bias: 0.1, gamma: 0.3, noise: 0.005, blur_prob: 0.2, vflip_prob: 0.5, vshift: 1.5, occlude_prob: 0.3}
optim: {name: adam, lr: 0.0005, schedule: cosine, warmup_steps: 50, min_lr_ratio: 0.02}
val:
  every: 1000
  datasets: [../shared/data/stereo/middlebury2001, ../shared/data/stereo/middlebury2003_quarter, ../shared/data/stereo/middlebury2005_third]
  rendered: [data/render/val_flying, data/render/val_rooms, data/render/val_bin]
  max_rendered: 3
  sgm: true
  sgm_p1: 1.0
  sgm_p2: 8.0
steps: 1000
batch_size: 8
seed: 2
out_dir: runs/lever-luo9s-renders-4x
checkpoint_every: 250
keep_checkpoints: 4
log_every: 50
threads: 1
max_minutes: 90
