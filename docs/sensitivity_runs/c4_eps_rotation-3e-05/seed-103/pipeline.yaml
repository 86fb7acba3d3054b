# Member c4_eps_rotation-3e-05/seed-103 of sweep 'sensitivity' (sensitivity.yaml): c4.yaml with pipeline = ../paper/c4.yaml, settle.eps_rotation = 3e-05, seed 103.
# Written by packbed sweep; edit the sweep file, not this one.
name: sensitivity.c4_eps_rotation-3e-05
seed: 103
column:
  diameter: 10.0
particles:
- shape: cylinder
  diameter: 1.0
  height: 1.0
  markers: 750
stages:
- name: gravity
  forces:
  - gravity
- name: gravity+centrifugal
  forces:
  - gravity
  - force: centrifugal
    magnitude: 1.0
- name: gravity-final
  forces:
  - gravity
settle:
  stiffness: 100.0
  time_step: 0.001
  eps_translation: 1.0e-05
  eps_rotation: 3.0e-05
  mobility_translation: 1.0
  mobility_rotation: 1.0
  step: fixed
  max_steps: 200000
stop:
  fill_height: 20.0
analysers:
- geometric
- analyser: montecarlo
  points: 2000000
- radial
- centres
- overlap
- axial
