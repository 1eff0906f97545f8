# Reference of paper_orientation: asphericity 1.5 with uniformly random orientations of the
# pores (the dashed lines of the paper's orientation figure). Same base as paper_orientation.
# 2 replicates: 2 jobs, ~1 min here.
study: paper_orientation_random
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
design:
  product:
    geometry.pores.asphericity: {values: [1.5]}
    geometry.pores.orientation: {values: [random]}
replicates: 2
seed: 15
executor: {kind: process, workers: 2}
output: results/paper_orientation_random
