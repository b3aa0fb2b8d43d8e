# The shipped narrow model's CPU recipe (~60-90 minutes on 2 shared cores; see rapnet/weights/MODEL_CARD.md).
# Data: `rapnet render` sets (flying, rooms, bin) in /work/data/render, and 400 procedural
# layered-plane pairs: python -c "from rapnet.train.procedural import write_procedural_dataset as w; w('/work/data_h5/procedural', 400, seed=1, height=240, width=320, max_disp=64)"
model: {preset: luo9n}
data:
  train: [/work/data/render/flying, /work/data/render/rooms, /work/data/render/bin, /work/data_h5/procedural]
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
  datasets: [/work/shared/data/stereo/middlebury2001, /work/shared/data/stereo/middlebury2003_quarter, /work/shared/data/stereo/middlebury2005_third]
  rendered: [/work/data/render/val_flying, /work/data/render/val_rooms, /work/data/render/val_bin]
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
