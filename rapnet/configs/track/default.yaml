# Tracking of detected bricks (rapnet.perception.track.TrackConfig); pixels and frames.
# KCF costs about 2-4 ms per brick and frame at 640x480 on this machine, CSRT 50-70 ms
# (python -m rapnet.bench.tracking): follow with KCF, let re-detection correct it.
tracker: kcf            # kcf | csrt
redetect_every: 10      # frames between re-detections (0: only on loss, drift or request)
match_iou: 0.3          # least IoU for a detection to continue a target
match_colour: true      # continue only a target of the same colour
max_scale_change: 0.5   # drift: the box's area changes by more than this fraction in a frame
max_shift_px: 40.0      # drift: the box's centre jumps more than this in a frame
max_lost_frames: 30     # frames a lost target keeps its id before it is dropped
