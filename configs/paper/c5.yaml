# Case C5 of the published study (SPEC section 3): dense packing of equilateral
# cylinders (D = H = 1) in a column of Dc/Dp = 15, filled to 20 Dp. Each element
# settles three times: (1) under gravity, (2) under gravity plus the artificial
# centrifugal force F_CF = 1.0 that presses it toward the wall and the bed, and
# (3) under gravity again, so that the artificial force does not shape its rest state.
# Every settle value is the published one (they are also packbed's defaults).
name: c5
seed: 105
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
  - name: gravity+centrifugal
    forces:
      - gravity
      - force: centrifugal
        magnitude: 1.0
  - name: gravity-final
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
