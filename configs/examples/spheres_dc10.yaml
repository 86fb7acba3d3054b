# Dense spheres (D = 1) in a column of Dc/Dp = 10, filled to 20 Dp: the dense procedure of the published
# cases C4-C6 (gravity, gravity + centrifugal F_CF = 1.0, gravity again) with the fast preset. The sphere
# counterpart of configs/paper/c4.yaml, for `packbed calibrate` (README, "A bed at a target porosity").
name: spheres_dc10
seed: 110
column:
  diameter: 10.0
particles:
  - shape: sphere
    diameter: 1.0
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
  preset: fast
stop:
  fill_height: 20.0
analysers:
  - geometric
  - analyser: montecarlo
    points: 1000000
  - radial
