# The hand-eye marker (rapnet.perception.marker.MarkerConfig): a matt magenta sphere on the
# tool (size and offset: the tool entry of the arm config), found by colour in both images.
hue_deg: [285.0, 325.0]     # magenta; no Lego colour of the palette is this hue and saturated
min_saturation: 0.55        # 0..1
min_value: 0.3              # 0..1
min_area_px: 12             # least blob area, left image
min_fill: 0.72              # blob area / enclosing circle: a cut or half-hidden sphere fails
max_row_diff_px: 1.5        # the two centroids' rows (rectified pair)
z_range_m: [0.1, 0.6]       # depths searched
size_tolerance: 0.4         # blob radius vs f * radius / z, fraction
max_area_ratio: 1.25        # left vs right blob area: a sphere half hidden from one camera fails
