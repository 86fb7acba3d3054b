# Four-hole cylinders (D = H = 1, four 0.2 Dp holes on a 0.5 Dp pitch circle), a steam-reforming
# catalyst shape, poured into a Dc = 5 column, 5 Dp high, with the fast preset. The holes are void
# for every analyser; a wall between holes is 0.15 Dp, which 1000 markers resolve (docs/stability.md).
name: four_hole_cylinder
seed: 43
column:
  diameter: 5.0
particles:
  - shape: multihole_cylinder
    diameter: 1.0
    height: 1.0
    holes: 4
    hole_diameter: 0.2
    pitch_diameter: 0.5
    markers: 1000
stages:
  - name: gravity
    forces: [gravity]
settle:
  preset: fast
stop:
  fill_height: 5.0
analysers:
  - geometric
  - analyser: montecarlo
    points: 200000
    z_min: 1.0
