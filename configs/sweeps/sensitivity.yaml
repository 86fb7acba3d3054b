# Which knobs of the method move the result: a loose case (C1) and a dense case
# (C4), one knob at a time away from the published settings, 3 seeds each.
# The first entry is the baseline (the case files as shipped); every other entry
# changes one knob over a wide range (the rest bands 0.1x to 10x separately).
# 46 groups x 3 seeds = 138 beds at the published fixed step: many hours of CPU.
#   packbed sweep configs/sweeps/sensitivity.yaml --out runs/sensitivity
#   packbed report runs/sensitivity      # summary.csv: interior porosity, ring mean, mean overlap per group
name: sensitivity
seeds: [101, 102, 103]
matrix:
  - pipeline: &cases [../paper/c1.yaml, ../paper/c4.yaml]
  - pipeline: *cases
    settle.eps_translation: [1.0e-6, 3.0e-6, 3.0e-5, 1.0e-4]
  - pipeline: *cases
    settle.eps_rotation: [1.0e-6, 3.0e-6, 3.0e-5, 1.0e-4]
  - pipeline: *cases
    settle.stiffness: [30.0, 300.0, 1000.0]
  - pipeline: *cases
    particles[0].markers: [250, 1500, 3000]
  - pipeline: *cases
    settle.time_step: [5.0e-4, 2.0e-3]
  - pipeline: *cases
    settle.scheme: [explicit]
  - pipeline: *cases
    settle.step: [adaptive]
  - pipeline: *cases
    settle.spawn_clearance: [0.1, 2.0, 5.0]
  - pipeline: *cases
    settle.edge_check: [true]
