# A SCARA-like 3-joint arm of the example lab: standard DH (seed Eq. 2.8), lengths in mm, angles in rad.
name: dh
label: Lab SCARA (example lab package)
convention: standard
units: {length: mm, angle: rad}
joints:
  - {type: revolute, alpha: 0, a: 250.0, theta: 0, d: 120.0, limits: [-2.5, 2.5]}
  - {type: revolute, alpha: 3.14159265359, a: 200.0, theta: 0, d: 0, limits: [-2.5, 2.5]}
  - {type: prismatic, alpha: 0, a: 0, theta: 0, d: 0, limits: [0, 150.0]}
