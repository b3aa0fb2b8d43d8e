description: SAD over a 9x9 window, winner-take-all (the course's block matching baseline)
ndisp: 64
cost: {name: sad, window: 9}
optimise: {name: wta}
