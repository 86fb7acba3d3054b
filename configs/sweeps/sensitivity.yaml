# Which knobs of the method move the result: a loose case (C1) and a dense case
# (C4), one knob at a time away from the published settings, 3 seeds each.
# The first entry is the baseline (the case files as shipped); every other entry
# changes one knob over a wide range (the rest bands 0.1x to 10x separately).
# 46 groups x 3 seeds = 138 beds at the published fixed step.
# Cost, measured (docs/ensembles.md): the 138 members took 8.2 hours of member wall time, two at a
# time, so 4.1 hours on two free cores (2026-12-23, 19f3371 and eb11246). Member wall times, two at a
# time: C1 baseline 95-113 s, C1 with 3,000 markers 331-342 s; C4 baseline 249-263 s, C4 explicit
# scheme 463-508 s, C4 with 3,000 markers 998-1,044 s, C4 with eps_rotation 1e-6 520-584 s.
# Before the first run it was estimated at 8.4-10.9 CPU hours from a one-seed pilot at a reduced fill
# (scripts/sweep_cost.py, command in docs/ensembles.md); that estimate set the order of the knobs below.
#   packbed sweep configs/sweeps/sensitivity.yaml --out runs/sensitivity
#   packbed report runs/sensitivity      # summary.csv per group, tornado.png / tornado.csv: knobs ranked
#   python scripts/sensitivity_page.py runs/sensitivity --out docs/sensitivity.md
name: sensitivity
seeds: [101, 102, 103]
matrix:
  # cheapest knobs first (by the pilot estimate), so a sweep stopped and resumed across sessions has whole knobs early
  - pipeline: &cases [../paper/c1.yaml, ../paper/c4.yaml]
  - pipeline: *cases
    settle.step: [adaptive]
  - pipeline: *cases
    settle.edge_check: [true]
  - pipeline: *cases
    settle.scheme: [explicit]
  - pipeline: *cases
    settle.time_step: [5.0e-4, 2.0e-3]
  - pipeline: *cases
    settle.stiffness: [30.0, 300.0, 1000.0]
  - pipeline: *cases
    settle.spawn_clearance: [0.1, 2.0, 5.0]
  - pipeline: *cases
    settle.eps_translation: [1.0e-6, 3.0e-6, 3.0e-5, 1.0e-4]
  - pipeline: *cases
    particles[0].markers: [250, 1500, 3000]
  - pipeline: *cases
    settle.eps_rotation: [1.0e-6, 3.0e-6, 3.0e-5, 1.0e-4]
