# Quadrilobe extrudates (four lobes of 0.6 Dp inside a 1 Dp circle, creases rounded to 0.05 Dp,
# 2 Dp long) poured loosely into a Dc = 6 column, 5 Dp high, with the fast preset.
# `packbed check-shape quadrilobe` checks the shape; docs/plugins.md describes the extrusion family.
name: quadrilobe
seed: 42
column:
  diameter: 6.0
particles:
  - shape: quadrilobe
    diameter: 1.0
    lobe_diameter: 0.6
    crease_radius: 0.05
    height: 2.0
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
  - analyser: overlap
    points: 20000
