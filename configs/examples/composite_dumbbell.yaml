# Dumbbells built from primitives: two spheres of 0.6 Dp joined by a 0.3 Dp cylinder (the
# composite shape: a union of spheres, cylinders and boxes placed in the shape's frame).
name: composite_dumbbell
seed: 45
column:
  diameter: 5.0
particles:
  - shape: composite
    parts:
      - {type: sphere, centre: [0.0, 0.0, -0.45], diameter: 0.6}
      - {type: cylinder, centre: [0.0, 0.0, 0.0], diameter: 0.3, height: 0.9}
      - {type: sphere, centre: [0.0, 0.0, 0.45], diameter: 0.6}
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
