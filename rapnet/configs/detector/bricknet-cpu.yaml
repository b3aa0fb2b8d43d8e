# The shipped brick detector's CPU recipe (about 25 minutes on one shared core; see
# rapnet/weights/MODEL_CARD.md). Data (seeds of their own, not the localisation bench's 2611):
# (the README's "Training data" section; folders relative to where you run it)
#   rapnet render --family bin --count 240 --out data/detector/bin --seed 31 --workers 1 --lean
#   rapnet render --family bin --scene rapnet/configs/scenes/bin_robot.yaml --count 120 \
#     --out data/detector/bin_robot --seed 32 --workers 1 --lean
#   rapnet render --family bin --count 240 --out data/detector/bin2 --seed 33 --workers 1 --lean
data: [data/detector/bin, data/detector/bin2, data/detector/bin_robot]
width: 24
crop: [256, 256]
scale: [0.8, 1.25]
batch_size: 8
steps: 2000
lr: 0.002
warmup_steps: 100
seed: 0
out_dir: runs/bricknet-cpu
checkpoint_every: 100
log_every: 25
threads: 1
max_minutes: 25
