# Spheres (D = 1) packed densely in a Dc = 5 column, 6 Dp high: each sphere settles under
# gravity, is pressed toward the wall by the centrifugal force, then settles under gravity
# again (the dense procedure of SPEC section 2). Finishes in a few seconds (adaptive step).
name: spheres
seed: 22
column:
  diameter: 5.0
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
  - analyser: surface     # a_v, d_32, sphericity (over the same window as montecarlo)
    z_min: 1.0
  - analyser: pressure_drop   # Δp/L of 3 mm spheres in water at Re_p = 5 (needs units: below)
    density: 998.0
    viscosity: 1.0e-3
    reynolds: 5.0
    z_min: 1.0
units:
  particle_size: 3 mm     # one Dp, for the physical values (a_v in 1/m, Δp/L in Pa/m)
