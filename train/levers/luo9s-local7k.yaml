# The slim 9x9 net (16 channels, a quarter of luo9n's multiply-adds: the speed budget of the
# robot PC's CPU) from scratch on the textured procedural pairs mixed with the renders, with the
# shortcut removers of the generalisation levers: vertical misalignment of the right view
# (sub-pixel, up to 1.5 px) and flat occluding boxes pasted into it. Data: README.md's
# "Training data" commands, read relative to the working directory (`rapnet train --data DIR`
# for other folders); the lever runs it was chosen by, and how long it took: rapnet/weights/MODEL_CARD.md.
model: {preset: luo9s, local_norm: 7, local_eps: 0.02, local_keep: true}
data:
  train: [data/proclib, data/procedural, data/render/flying, data/render/rooms, data/render/bin]
  weights: [2.0, 0.5, 0.5, 0.5, 0.5]
  val_fraction: 0.0
  crop_height: 48
  crop_width: 64
  max_disp: 128
  max_scenes: 500
  rescan_every: 250            # pick up scenes rendered while training
  augment: {gain: 0.2, bias: 0.1, gamma: 0.3, noise: 0.02, blur_prob: 0.2, vflip_prob: 0.5, vshift: 1.5, occlude_prob: 0.3}
optim: {name: adam, lr: 0.002, schedule: cosine, warmup_steps: 200, min_lr_ratio: 0.02}
val:
  every: 1250
  datasets: [../shared/data/stereo/middlebury2001, ../shared/data/stereo/middlebury2003_quarter, ../shared/data/stereo/middlebury2005_third]
  rendered: [data/render/val_flying, data/render/val_rooms, data/render/val_bin]
  max_rendered: 3
  sgm: true
  sgm_p1: 1.0
  sgm_p2: 8.0
steps: 2500
batch_size: 8
seed: 1
out_dir: runs/lever-luo9s-local7k
checkpoint_every: 250
keep_checkpoints: 4
log_every: 50
threads: 1
max_minutes: 150
