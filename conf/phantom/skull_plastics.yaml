# A skull-sized scanning phantom (seed §4.4: plastic and rubber objects in a phantom skull, seven
# fiducials), in image (CT) coordinates, mm. Materials are class labels of the spectral library the
# emulated spectrometer serves (RaMPP polymers: PS polystyrene, PC polycarbonate, PVC, PA polyamide).
name: skull_plastics
objects:
  - {name: cup, shape: cylinder, center_mm: [-25, -20, 0], radius_mm: 14, height_mm: 30, material: PS}
  - {name: block, shape: box, center_mm: [25, -20, 0], size_mm: [30, 24, 30], material: PC}
  - {name: ball, shape: sphere, center_mm: [-25, 22, 0], radius_mm: 15, material: PVC}
  - {name: plug, shape: cylinder, center_mm: [25, 22, 0], radius_mm: 12, height_mm: 30, material: PA}
fiducials_mm:
  - [60, 0, -10]
  - [-60, 5, -10]
  - [0, 55, -5]
  - [0, -55, -5]
  - [40, 40, 25]
  - [-40, 35, 30]
  - [0, -30, 35]
# Default scan plan: a grid through the objects' mid-plane (z = 0), 10 mm spacing; points between
# the objects find no sample (no marker).
plan:
  kind: grid
  center_mm: [0, 0, 0]
  size_mm: [80, 70]
  spacing_mm: 10
