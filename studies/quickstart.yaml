# Quick start study: how the expansion of the pores opens the cells of a foam at fixed 60 %
# porosity. Varies geometry.pores.expansion (1.0 = closed cells ... 1.6), holds the PSD
# (monodisperse 100 um), the porosity and the 1 mm periodic box; 2 replicates per point
# (6 jobs, about 30 s here). Until the solver lands a job is the geometry stage (packing,
# modification, porosity calibration) and reports porosity, open-cell fraction and overlap.
# Writes results/quickstart/results.csv, summary.csv, study.json and expansion.png.
study: quickstart
base:
  geometry:
    box: [1 mm, 1 mm, 1 mm]
    pores:
      size_distribution: {kind: monodisperse, diameter: 100 um}
      porosity: 0.60
    packing: {equilibration_collisions: 50, growth_rate: 0.05}
design:
  product:
    geometry.pores.expansion: {values: [1.0, 1.3, 1.6]}
replicates: 2
seed: 7
output: results/quickstart
