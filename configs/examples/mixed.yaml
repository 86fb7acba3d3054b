# A mixed bed: by number, half equilateral cylinders, 30 % Raschig rings, 20 % spheres,
# poured loosely into a Dc = 5 column, 6 Dp high. bed.csv gives each element's shape and
# parameters (blank where a parameter does not apply). Finishes in a few seconds (adaptive step).
name: mixed
seed: 23
column:
  diameter: 5.0
particles:
  - shape: cylinder
    diameter: 1.0
    height: 1.0
    fraction: 0.5
  - shape: raschig_ring
    diameter: 1.0
    height: 1.0
    inner_diameter: 0.5
    fraction: 0.3
  - shape: sphere
    diameter: 1.0
    fraction: 0.2
stages:
  - name: gravity
    forces: [gravity]
settle:
  step: adaptive          # the fast preset; remove for the published fixed dt
stop:
  fill_height: 6.0
analysers:
  - geometric
  - analyser: montecarlo
    points: 200000
    z_min: 1.0
  - centres
  - radial
  - axial
  - analyser: overlap
    points: 20000         # the study used 750,000 per element; this is a quick look
