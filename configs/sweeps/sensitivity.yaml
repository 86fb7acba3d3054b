# Which knobs of the method move the result: a loose case (C1) and a dense case
# (C4), one knob at a time away from the published settings, 3 seeds each.
# The first entry is the baseline (the case files as shipped); every other entry
# changes one knob over a wide range (the rest bands 0.1x to 10x separately).
# 46 groups x 3 seeds = 138 beds at the published fixed step.
# Cost, estimated before running it (not run yet): about 8.4-10.9 CPU hours, so 4-6 hours on two
# free cores. From a one-seed pilot (seed 101) of each baseline and of each knob's dearest values at a
# reduced fill, 150 elements (about 3 Dp) and no analyser, by scripts/sweep_cost.py (command in
# docs/ensembles.md; 2026-12-18, 2-core machine at load 7-14, CPU seconds of the process): the CPU per
# element, scaled by the baseline's whole-bed cost (C1 69, C4 197 ms per element, docs/performance.md
# C1-C6 table) to 1,028 (C1) and 1,145 (C4) elements, plus 24 / 32 s of analysis per bed. CPU minutes
# per member:
#   C1: baseline 1.6; eps_translation 1e-6 1.9; eps_rotation 1e-6 2.4; stiffness 30 1.8, 1000 1.4;
#       markers 3000 4.5; time_step 5e-4 2.2; scheme explicit 2.3; spawn_clearance 5 1.6; edge_check 1.7
#   C4: baseline 4.3; eps_translation 1e-6 5.6; eps_rotation 1e-6 9.0; stiffness 30 4.5, 1000 4.3;
#       markers 3000 14.4; time_step 5e-4 6.6; scheme explicit 11.8 (2 of its 150 pilot elements
#       stopped at the 200,000-step cap); spawn_clearance 5 4.2; edge_check 5.0
# The other values are counted between the baseline and their knob's dearest value (step adaptive at
# the baseline's cost, an upper bound). CPU hours per knob, both cases, 3 seeds: baseline 0.29,
# eps_translation 1.3-1.5, eps_rotation 1.5-2.3, stiffness 0.9, markers 1.5-2.9, time_step 0.7-0.9,
# scheme 0.7, step 0.3, spawn_clearance 0.9, edge_check 0.3.
#   packbed sweep configs/sweeps/sensitivity.yaml --out runs/sensitivity
#   packbed report runs/sensitivity      # summary.csv per group, tornado.png / tornado.csv: knobs ranked
#   python scripts/sensitivity_page.py runs/sensitivity --out docs/sensitivity.md
name: sensitivity
seeds: [101, 102, 103]
matrix:
  # cheapest knobs first (the estimate above), so a sweep stopped and resumed across sessions has whole knobs early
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
