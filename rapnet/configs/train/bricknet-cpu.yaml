# The shipped brick detector's CPU recipe (about 25 minutes on one shared core; see
# rapnet/weights/MODEL_CARD.md). Data (seeds of their own, not the localisation bench's 2611):
#   rapnet render --family bin --count 240 --out /work/data/detnet_train --seed 31 --workers 1 --lean
#   rapnet render --family bin --scene rapnet/configs/scenes/bin_robot.yaml --count 120 \
#     --out /work/data/detnet_train_robot --seed 32 --workers 1 --lean
#   rapnet render --family bin --count 240 --out /work/data/detnet_train2 --seed 33 --workers 1 --lean
data: [/work/data/detnet_train, /work/data/detnet_train2, /work/data/detnet_train_robot]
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
