# A 3x3 soft census (census_input 3, census_sigma 0.02: each neighbour of the window a channel,
# clip((neighbour - centre) / 0.02, -1, 1)) under kernels [1, 1, 1, 3], a receptive field of 5: one 3x3 fewer than hard3-rf7.
# Lever, second step: the stage-1 run of luo9s-census-hard3-rf5.yaml fine-tuned with stage 4's recipe
# (rapnet/configs/train/luo9s-faint-cpu.yaml: the faint-textured pairs at weight 6, sensor
# noise at most 0.005, 4000 steps at lr 5e-4), as luo9s-census-hard3-faint.yaml (luo9c's first 9-pixel run) did.
model: {preset: luo9s, census_input: 3, census_sigma: 0.02, kernels: [1, 1, 1, 3], init: runs/lever-luo9s-census-hard3-rf5/final.safetensors}
data:
  train: [data/proclib, data/procedural, data/render/flying, data/render/rooms, data/render/bin, data/procfaint]
  weights: [2.0, 0.5, 0.5, 0.5, 0.5, 6.0]
  val_fraction: 0.0
  crop_height: 48
  crop_width: 64
  max_disp: 128
  max_scenes: 500
  rescan_every: 0
  augment: {gain: 0.2, bias: 0.1, gamma: 0.3, noise: 0.005, blur_prob: 0.2, vflip_prob: 0.5, vshift: 1.5, occlude_prob: 0.3}
optim: {name: adam, lr: 0.0005, schedule: cosine, warmup_steps: 50, min_lr_ratio: 0.02}
val:
  every: 4000
  datasets: [../shared/data/stereo/middlebury2001, ../shared/data/stereo/middlebury2003_quarter, ../shared/data/stereo/middlebury2005_third]
  rendered: [data/render/val_flying, data/render/val_rooms, data/render/val_bin]
  max_rendered: 3
  sgm: true
  sgm_p1: 1.0
  sgm_p2: 8.0
steps: 4000
batch_size: 8
seed: 2
out_dir: runs/lever-luo9s-census-hard3-rf5-faint
checkpoint_every: 500
keep_checkpoints: 4
log_every: 50
threads: 1
max_minutes: 90
