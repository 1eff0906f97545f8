# Quick start study: effective thermal conductivity of a foam versus its porosity.
# Varies geometry.pores.porosity (40 %, 55 %, 70 %); holds the pores (monodisperse 200 um,
# expanded by 1.3 so the cells open), the 1 mm periodic box, air in the pores and the paper's
# solid (k_solid 395.2 mW/m/K), radiation on (paper model, emissivity 0.9); 25 um particle
# spacing (64,000 particles, Richardson-extrapolated). 2 replicates per point: 6 jobs, about
# a minute here. Writes results/quickstart/results.csv, summary.csv, study.json, porosity.png.
study: quickstart
base:
  geometry:
    box: [1 mm, 1 mm, 1 mm]
    pores:
      size_distribution: {kind: monodisperse, diameter: 200 um}
      porosity: 0.55
      expansion: 1.3
    packing: {equilibration_collisions: 50, growth_rate: 0.05}
  solver:
    direction: z
    resolution: 25 um
    radiation: {enabled: true, model: paper, emissivity: 0.9, rays_per_element: 64}
design:
  product:
    geometry.pores.porosity: {values: [0.40, 0.55, 0.70]}
replicates: 2
seed: 7
output: results/quickstart
