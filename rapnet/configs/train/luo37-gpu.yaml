# The paper's 37x37 network on one CUDA GPU (untested here: no GPU on the build machine).
model: {preset: luo37}
data:
  train: [data/render/flying, data/render/rooms, data/render/bin]   # README.md's "Training data" commands
  crop_height: 64
  crop_width: 128
  max_disp: 192
optim: {name: adam, lr: 0.001, schedule: cosine, warmup_steps: 500}
val:
  every: 2000
  datasets: [../shared/data/stereo/middlebury2001, ../shared/data/stereo/middlebury2003_quarter, ../shared/data/stereo/middlebury2005_third]
steps: 40000
batch_size: 16
out_dir: runs/luo37-gpu
checkpoint_every: 1000
log_every: 100
device: cuda
