# Skyhook gain around the paper's -1750 Ns/m on the bump, hil mode.
base: bump-skyhook-hil
grid:
  controller.k_dz_b: [-1000, -1750, -2500]
