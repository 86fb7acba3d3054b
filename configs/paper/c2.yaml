# Case C2 of the published study (SPEC section 3): loose packing of equilateral
# cylinders (D = H = 1) in a column of Dc/Dp = 15, gravity only, filled to 20 Dp.
# Every settle value is the published one (they are also packbed's defaults).
name: c2
seed: 102
column:
  diameter: 15.0
particles:
  - shape: cylinder
    diameter: 1.0
    height: 1.0
    markers: 750
stages:
  - name: gravity
    forces: [gravity]
settle:
  stiffness: 100.0
  time_step: 1.0e-3
  eps_translation: 1.0e-5
  eps_rotation: 1.0e-5
  mobility_translation: 1.0
  mobility_rotation: 1.0
  step: fixed
  max_steps: 200000
stop:
  fill_height: 20.0
analysers:
  - geometric
  - analyser: montecarlo
    points: 2000000
  - radial
  - centres
  - overlap
  - axial
