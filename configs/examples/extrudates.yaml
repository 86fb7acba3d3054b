# Extrudates broken to random lengths: cylinders of diameter 1 Dp whose length is lognormal
# around 2 Dp (median 2, sigma 0.3 of the log), cut to 1-4 Dp, in a Dc = 8 column filled to 6 Dp.
# Every element draws its own length; bed.csv and bed.npz record it, and the analysers and
# `packbed export` use each element's own shape. markers is a count per element, so the
# longest extrudates get the sparsest markers: size it for the largest shape drawn.
name: extrudates
seed: 31
column:
  diameter: 8.0
particles:
  - shape: cylinder
    diameter: 1.0
    height: {distribution: lognormal, median: 2.0, sigma: 0.3, min: 1.0, max: 4.0}
    markers: 1500
stages:
  - name: gravity
    forces: [gravity]
settle:
  preset: fast
stop:
  fill_height: 6.0
analysers:
  - geometric
  - analyser: montecarlo
    points: 200000
    z_min: 1.0
  - radial
  - analyser: overlap
    points: 20000         # a grid per element, each its own shape: a quick look
