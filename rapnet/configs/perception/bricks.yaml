# Brick detector config: colour models fitted by `rapnet perception fit` on 30 labelled
# samples; lengths in mm, depths in m (see rapnet.perception.config.PerceptionConfig).
max_colour_distance: 5.0
z_range_m: [0.3, 0.5]
detection_method: census-sgm
min_height_mm: 4.5
recheck_height_mm: 2.0           # ROI heights of a smooth side face come out low (see PerceptionConfig)
wall_height_mm: 18.0
tray_floor_mm: 6.0
step_mm: 8.0
merge_delta_e: 25.0
floor_colour_distance: 4.0
floor_edge: 45.0                 # Lab gradient of a floor-coloured brick's studs and sides (see PerceptionConfig)
floor_max_std: 8.0
min_area_px: 60
open_px: 1
border_margin_px: 2
sizes: [1x2, 1x4, 2x2, 2x4, 2x6]
size_tolerance_mm: 5.0
min_valid_fraction: 0.25
min_visible_fraction: 0.3
top_band_mm: 3.0
unary_top: true                  # a learned preset's top heights corrected by its cost's own winners (see PerceptionConfig)
size_model: ../../weights/sizes.onnx  # a learned second opinion on each located brick's size (see PerceptionConfig)
size_model_confidence: 0.3
size_model_none: 0.9             # the size model's p(none) at which a located target is no brick (see PerceptionConfig)
size_model_loose: 0.6           # the model's size taken where the footprint fits it within twice the tolerance (see PerceptionConfig)
size_model_relabel: 0.4         # the model's size taken, the footprint's position kept with a doubt, where the footprint fits it neither way (see PerceptionConfig)
size_model_unknown: 0.7         # the model's size taken for a target of no size, at the footprint's position with a doubt (see PerceptionConfig)
colour_model: ../../weights/colours.onnx  # a learned second opinion on each located brick's plastic (see PerceptionConfig)
colour_model_confidence: 0.5
colour_model_weight: 0.5         # the plastic of the model's and the classifier's opinions pooled, with equal weights (see PerceptionConfig)
crop_model_flips: true          # the size and colour models average over the window and its three flips (see PerceptionConfig)
colour_classifier: bricks.colour.npz  # names each located brick's plastic; the Gaussians gate (see PerceptionConfig)
notes:
  classifier: {data: 'bin_robot renders of rapnet.bench.localisation.render_cache, seeds 5611-5660, 12 each (600 samples)',
    command: 'rapnet perception fit --data DIR (x50) --classifier --located luo-onnx-roi --out bricks.yaml',
    inputs: [top, side, clip], faces: 12665, located_targets: 13394, train_accuracy: 0.9063}
  fitted_on: [/tmp/p2/fit30/000000, /tmp/p2/fit30/000001, /tmp/p2/fit30/000002, /tmp/p2/fit30/000003, /tmp/p2/fit30/000004,
    /tmp/p2/fit30/000005, /tmp/p2/fit30/000006, /tmp/p2/fit30/000007, /tmp/p2/fit30/000008, /tmp/p2/fit30/000009, /tmp/p2/fit30/000010,
    /tmp/p2/fit30/000011, /tmp/p2/fit30/000012, /tmp/p2/fit30/000013, /tmp/p2/fit30/000014, /tmp/p2/fit30/000015, /tmp/p2/fit30/000016,
    /tmp/p2/fit30/000017, /tmp/p2/fit30/000018, /tmp/p2/fit30/000019, /tmp/p2/fit30/000020, /tmp/p2/fit30/000021, /tmp/p2/fit30/000022,
    /tmp/p2/fit30/000023, /tmp/p2/fit30/000024, /tmp/p2/fit30/000025, /tmp/p2/fit30/000026, /tmp/p2/fit30/000027, /tmp/p2/fit30/000028,
    /tmp/p2/fit30/000029]
  samples: 30
  pixels: {black: 6163, bright_blue: 6056, bright_green: 6318, bright_pink: 4887, bright_red: 4722, bright_yellow: 5785, dark_blue: 4643,
    dark_bluish_grey: 6705, dark_green: 5548, dark_red: 7693, dark_tan: 5997, light_bluish_grey: 4188, lime: 6713, medium_azure: 6198,
    medium_lavender: 6128, orange: 5494, reddish_brown: 4733, sand_blue: 6142, tan: 6063, white: 6956}
colours:
  black:
    lab: [23.027, -1.581, -7.77]
    cov:
    - [192.1901, 7.7989, -18.6628]
    - [7.7989, 25.9229, -14.283]
    - [-18.6628, -14.283, 22.7539]
  bright_blue:
    lab: [35.871, 14.277, -50.616]
    cov:
    - [155.6781, -19.3499, -68.8633]
    - [-19.3499, 115.1247, -115.7059]
    - [-68.8633, -115.7059, 173.7343]
  bright_green:
    lab: [50.984, -33.396, 28.215]
    cov:
    - [357.394, -159.9804, 148.1059]
    - [-159.9804, 133.3258, -103.9053]
    - [148.1059, -103.9053, 94.5469]
  bright_pink:
    lab: [67.115, 11.608, -1.977]
    cov:
    - [327.61, -42.1804, 17.2233]
    - [-42.1804, 150.7425, -82.9824]
    - [17.2233, -82.9824, 86.4321]
  bright_red:
    lab: [38.297, 52.12, 42.047]
    cov:
    - [167.2678, 86.4988, 67.2215]
    - [86.4988, 193.8365, 175.5735]
    - [67.2215, 175.5735, 174.1604]
  bright_yellow:
    lab: [73.093, -7.426, 56.824]
    cov:
    - [328.992, -56.1494, 115.7459]
    - [-56.1494, 97.6465, -28.5202]
    - [115.7459, -28.5202, 187.6661]
  dark_blue:
    lab: [27.872, 2.645, -26.423]
    cov:
    - [394.0742, -30.177, -43.7968]
    - [-30.177, 34.4263, -39.8539]
    - [-43.7968, -39.8539, 93.7247]
  dark_bluish_grey:
    lab: [52.825, -0.676, 4.514]
    cov:
    - [269.4904, 27.9698, 18.8526]
    - [27.9698, 78.784, -28.127]
    - [18.8526, -28.127, 45.2091]
  dark_green:
    lab: [41.994, -31.387, 17.947]
    cov:
    - [334.4719, -106.4403, 52.4417]
    - [-106.4403, 75.5704, -43.6643]
    - [52.4417, -43.6643, 35.6634]
  dark_red:
    lab: [26.056, 38.503, 22.957]
    cov:
    - [214.959, 150.0732, 89.7727]
    - [150.0732, 183.6148, 131.3151]
    - [89.7727, 131.3151, 123.8834]
  dark_tan:
    lab: [51.783, 3.41, 11.027]
    cov:
    - [305.2369, 52.7419, 41.2691]
    - [52.7419, 58.1643, -9.3329]
    - [41.2691, -9.3329, 31.6822]
  light_bluish_grey:
    lab: [62.379, 1.083, -2.253]
    cov:
    - [426.778, -28.5061, 30.2958]
    - [-28.5061, 71.6525, -44.5214]
    - [30.2958, -44.5214, 68.854]
  lime:
    lab: [71.862, -19.513, 62.099]
    cov:
    - [349.8194, 60.8912, 160.6663]
    - [60.8912, 104.476, -53.6197]
    - [160.6663, -53.6197, 263.5994]
  medium_azure:
    lab: [58.146, -23.746, -12.654]
    cov:
    - [312.9036, -112.6358, -21.6838]
    - [-112.6358, 86.5291, -17.5067]
    - [-21.6838, -17.5067, 49.7587]
  medium_lavender:
    lab: [52.83, 25.871, -18.18]
    cov:
    - [354.0057, 42.5546, 28.693]
    - [42.5546, 130.3991, -70.2703]
    - [28.693, -70.2703, 74.5219]
  orange:
    lab: [62.295, 14.658, 56.888]
    cov:
    - [288.005, -72.4053, 171.4708]
    - [-72.4053, 244.0198, 21.794]
    - [171.4708, 21.794, 198.0372]
  reddish_brown:
    lab: [24.592, 16.164, 20.816]
    cov:
    - [145.1584, 54.9897, 58.5476]
    - [54.9897, 58.1806, 33.6299]
    - [58.5476, 33.6299, 61.0793]
  sand_blue:
    lab: [51.769, 2.013, -14.556]
    cov:
    - [333.023, 45.1895, -47.8827]
    - [45.1895, 49.3873, -33.4365]
    - [-47.8827, -33.4365, 54.5395]
  tan:
    lab: [72.257, 0.526, 17.957]
    cov:
    - [262.0086, -10.6587, 6.0269]
    - [-10.6587, 96.7494, -37.0573]
    - [6.0269, -37.0573, 76.9378]
  white:
    lab: [75.896, 2.066, 0.938]
    cov:
    - [260.1073, 26.4199, -0.5305]
    - [26.4199, 100.2778, -54.0728]
    - [-0.5305, -54.0728, 62.6734]
