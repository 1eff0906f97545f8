# The paper's Fig. "k versus orientation": asphericity 1.5, the long axes of all pores at a
# polar angle of 0 - 90 deg from the heat flow (azimuth 0), porosity 75 %, expansion 1.5.
# The random-orientation reference of the paper's figure is studies/paper_orientation_random.yaml.
# Holds the paper's PSD, 1.5 mm box, 25 um spacing, radiation.
# 2 replicates: 10 jobs, ~4 min on 2 workers here.
study: paper_orientation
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
    geometry.pores.orientation.polar: {values: [0 deg, 22.5 deg, 45 deg, 67.5 deg, 90 deg]}
replicates: 2
seed: 15
executor: {kind: process, workers: 2}
output: results/paper_orientation
