description: ZSAD over a 9x9 window, winner-take-all with parabola subpixel
ndisp: 64
cost: {name: zsad, window: 9}
optimise: {name: wta}
refine:
  - {name: subpixel, method: parabola}
