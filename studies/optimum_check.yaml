# The optimum of results/optimize_insulation checked with radiation and at half the spacing,
# against the spherical-pore baseline and the paper's wording of the optimum (issue 17):
# 1. spherical pores, expansion 1.5 (the paper studies' base; 25 um),
# 2. "the paper's direction": the optimum's shape with its short axes perpendicular to the
#    heat flow, as the paper's conclusion words it (polar 90 deg, roll 90 deg; 25 um),
# 3. the optimum (the exact values of best.json's design; 25 um),
# 4. the optimum at 12.5 um (the discretisation of the thin pores).
# Radiation on (the paper's model at 10 degC), the same seeds as the optimization (seed 21):
# the conduction of point 3 is the optimizer's own value. 2 replicates: 8 jobs, ~10 min on
# 2 workers here.
study: optimum_check
base:
  geometry:
    box: [1.5 mm, 1.5 mm, 1.5 mm]
    pores:
      size_distribution: {kind: exponential, mean_diameter: 75 um, min_diameter: 20 um, max_diameter: 400 um}
      porosity: 0.75
      expansion: 1.5
      shape: {elongation: 1.0, flattening: 1.0}
      orientation: {polar: 90 deg, azimuth: 0 deg, roll: 0 deg, concentration: 0}
    packing: {equilibration_collisions: 50, growth_rate: 0.05}
  solver:
    direction: z
    resolution: 25 um
    radiation: {enabled: true, model: paper, emissivity: 0.9, rays_per_element: 64}
design:
  zip:
    geometry.pores.expansion: {values: [1.5, 1.2760818985465656, 1.2760818985465656, 1.2760818985465656]}
    geometry.pores.shape.elongation: {values: [1.0, 1.98356036286284, 1.98356036286284, 1.98356036286284]}
    geometry.pores.shape.flattening: {values: [1.0, 3.5273747056006646, 3.5273747056006646, 3.5273747056006646]}
    geometry.pores.orientation.polar: {values: [90 deg, 90 deg, 1.5280117947569989 rad, 1.5280117947569989 rad]}
    geometry.pores.orientation.roll: {values: [0 deg, 90 deg, 0.1371411167774057 rad, 0.1371411167774057 rad]}
    geometry.pores.orientation.concentration: {values: [50.27199231711729, 50.27199231711729, 50.27199231711729, 50.27199231711729]}
    solver.resolution: {values: [25 um, 25 um, 25 um, 12.5 um]}
replicates: 2
seed: 21
executor: {kind: process, workers: 2}
output: results/optimum_check
