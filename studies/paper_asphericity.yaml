# The paper's Fig. "k versus asphericity": semi-axes (a s, a/s, a) at equal volume, s from
# 1.0 to 2.0, all long axes along the heat flow (orientation polar 0 deg), porosity 75 %,
# expansion 1.5. Holds the paper's PSD, 1.5 mm box, 25 um spacing, radiation.
# 2 replicates: 10 jobs, ~4 min on 2 workers here.
study: paper_asphericity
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
    geometry.pores.asphericity: {values: [1.0, 1.25, 1.5, 1.75, 2.0]}
    geometry.pores.orientation.polar: {values: [0 deg]}
replicates: 2
seed: 14
executor: {kind: process, workers: 2}
output: results/paper_asphericity
