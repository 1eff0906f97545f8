# Optimization at fixed porosity (the paper's demonstration B): minimise k_eff (conduction +
# radiation) over the pore expansion (1.2 - 3.0), the asphericity (1.0 - 2.0) and the polar
# angle of the long axes from the heat flow (0 - 90 deg) at 75 % porosity with the paper's
# exponential PSD, 1.5 mm box, 25 um spacing. Every evaluation is the mean over 2 replicates
# with common random numbers (the same seeds at every point). GN_DIRECT_L (global: a local
# method started at spherical pores stopped after 8 evaluations in the flat region around
# them, where elongating the pores at 45 deg raises k), at most 30 evaluations: 60 jobs,
# ~12 min here. The spherical-pore baseline at the same porosity is
# results/paper_asphericity (asphericity 1.0).
study: optimize_insulation
base:
  geometry:
    box: [1.5 mm, 1.5 mm, 1.5 mm]
    pores:
      size_distribution: {kind: exponential, mean_diameter: 75 um, min_diameter: 20 um, max_diameter: 400 um}
      porosity: 0.75
      expansion: 1.5
    packing: {equilibration_collisions: 50, growth_rate: 0.05}
  solver:
    direction: z
    resolution: 25 um
    radiation: {enabled: true, model: paper, emissivity: 0.9, rays_per_element: 64}
replicates: 2
seed: 21
executor: {kind: process, workers: 2}
output: results/optimize_insulation
optimize:
  objective: k_eff_W_mK
  variables:
    geometry.pores.expansion: [1.2, 3.0]
    geometry.pores.asphericity: [1.0, 2.0]
    geometry.pores.orientation.polar: [0 deg, 90 deg]
  algorithm: GN_DIRECT_L
  max_evals: 30
  xtol_rel: 1.0e-4
  ftol_rel: 1.0e-6
