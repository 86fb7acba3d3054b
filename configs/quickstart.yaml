# A small loose bed to try packbed: equilateral cylinders in a Dc = 5 column, 5 Dp high.
name: quickstart
seed: 1
column:
  diameter: 5.0
particles:
  - shape: cylinder
    diameter: 1.0
    height: 1.0
    markers: 750
stages:
  - name: gravity
    forces: [gravity]
settle:
  step: adaptive          # the fast preset; remove for the published fixed dt
stop:
  fill_height: 5.0
analysers:
  - geometric
  - analyser: montecarlo
    points: 200000
    z_min: 1.0
