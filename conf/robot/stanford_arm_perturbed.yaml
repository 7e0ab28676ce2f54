# Stanford Arm, perturbed model: seed Table 5.15 (= 5.27); fixed joint offsets not perturbed.
# original (standard) DH, seed Eq. 2.8: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha).
# Lengths in mm, angles in rad. For a revolute joint theta is the fixed offset theta_off,
# for a prismatic joint d is the fixed offset d_off (seed Eq. 2.1/2.2). Printed 1.5708/3.1416 are pi/2, pi.
name: dh
label: Stanford Arm (perturbed model, seed Table 5.15)
convention: standard
units: {length: mm, angle: rad}
joints:
  - {type: revolute, alpha: -1.4707963268, a: 5, theta: 0, d: 402}
  - {type: revolute, alpha: 1.7707963268, a: 15, theta: 0, d: 149}
  - {type: prismatic, alpha: -0.25, a: 10, theta: -1.6707963268, d: 0, limits: [0.0, 1000.0]}
  - {type: revolute, alpha: -1.7707963268, a: -15, theta: 0, d: 10}
  - {type: revolute, alpha: 1.6707963268, a: 5, theta: 0, d: 10}
  - {type: revolute, alpha: -0.2, a: -10, theta: 0, d: 253}
