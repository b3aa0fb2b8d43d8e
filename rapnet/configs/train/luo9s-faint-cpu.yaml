# Stage 4 of the slim net (luo9s, shipped): stage 3 (luo9s-quiet-cpu) fine-tuned 4000 steps with faint-textured
# procedural pairs (data/procfaint, 60 % of the draws: textures a few grey levels deep, gratings over such
# noise): the faint lever of rapnet/weights/MODEL_CARD.md (the train/levers/luo9s-faint6-4k.yaml run).
model: {preset: luo9s, init: runs/luo9s-quiet-cpu/final.safetensors}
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
  every: 1000
  datasets: [../shared/data/stereo/middlebury2001, ../shared/data/stereo/middlebury2003_quarter, ../shared/data/stereo/middlebury2005_third]
  rendered: [data/render/val_flying, data/render/val_rooms, data/render/val_bin]
  max_rendered: 3
  sgm: true
  sgm_p1: 1.0
  sgm_p2: 8.0
steps: 4000
batch_size: 8
seed: 2
out_dir: runs/luo9s-faint-cpu
checkpoint_every: 250
keep_checkpoints: 4
log_every: 50
threads: 2
max_minutes: 150
