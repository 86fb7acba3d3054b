# Raschig rings (D = H = 1, bore Di = 0.5) poured loosely into a Dc = 5 column, 6 Dp high.
# The bore is void for every analyser. Finishes in a few seconds (adaptive step).
name: raschig_rings
seed: 21
column:
  diameter: 5.0
particles:
  - shape: raschig_ring
    diameter: 1.0
    height: 1.0
    inner_diameter: 0.5
    markers: 750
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
