# A particle read from a mesh file: meshes/bean.stl, two merged spheres with a concave waist,
# written by `python configs/examples/make_meshes.py` (no download). `file:` is relative to this
# pipeline; `diameter:` sizes the mesh so the circle about its z axis holding it is 0.8 Dp wide.
# Depth and normal come from a signed-distance grid sampled at load (grid_spacing, Dp).
name: mesh_bean
seed: 44
column:
  diameter: 5.0
particles:
  - shape: mesh
    file: meshes/bean.stl
    diameter: 0.8
    grid_spacing: 0.015
    markers: 750
stages:
  - name: gravity
    forces: [gravity]
settle:
  preset: fast
stop:
  fill_height: 4.0
analysers:
  - geometric
  - analyser: montecarlo
    points: 200000
    z_min: 1.0
