# A small sweep to try packbed sweep (about a minute on 2 cores): the quick-start
# column at two diameters and two marker counts, 3 seeds each (12 members).
#   packbed sweep configs/sweeps/demo.yaml --out runs/demo && packbed report runs/demo
name: demo
pipeline: ../quickstart.yaml
seeds: [1, 2, 3]
matrix:
  column.diameter: [5, 6]
  particles[0].markers: [250, 750]
