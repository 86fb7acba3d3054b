# The published study as ensembles: C1-C6 at the published settings (each case
# file as shipped: fixed step, dt = 1e-3, k = 100, 750 markers), 5 seeds each.
# 30 beds; at the published step this is hours of CPU (C1 alone takes about
# 90 s of filling per bed, the dense and wide cases much longer):
#   packbed sweep configs/sweeps/validation.yaml --out runs/validation
#   packbed report runs/validation
# It is also 'packbed study': this sweep narrowed to the first seed of each case
# (--seeds N for more, --cases to choose, --preset to apply one to every member),
# followed by the validation page written from the members' reports.
# The report's headline values are the geometric plateau and the interior
# Monte Carlo porosity (both over 2 Dp <= z < 18 Dp, fixed by the fill height)
# with their 95 % confidence intervals over the seeds.
name: validation
seeds: {start: 101, count: 5}
matrix:
  pipeline: [../paper/c1.yaml, ../paper/c2.yaml, ../paper/c3.yaml, ../paper/c4.yaml, ../paper/c5.yaml,
             ../paper/c6.yaml]
