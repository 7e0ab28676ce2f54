# PUMA 560, perturbed model: seed Table 5.12 (= 5.24); fixed joint offsets not perturbed.
# original (standard) DH, seed Eq. 2.8: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha).
# Lengths in mm, angles in rad. For a revolute joint theta is the fixed offset theta_off,
# for a prismatic joint d is the fixed offset d_off (seed Eq. 2.1/2.2). Printed 1.5708/3.1416 are pi/2, pi.
name: dh
label: PUMA 560 (perturbed model, seed Table 5.12)
convention: standard
units: {length: mm, angle: rad}
joints:
  - {type: revolute, alpha: 1.6707963268, a: 5, theta: 0, d: -10}
  - {type: revolute, alpha: 0.2, a: 446.8, theta: 0, d: -5}
  - {type: revolute, alpha: -1.8207963268, a: 30.3, theta: 0, d: 145.05}
  - {type: revolute, alpha: 1.3707963268, a: -15, theta: 0, d: 441.8}
  - {type: revolute, alpha: -1.4707963268, a: 5, theta: 0, d: 10}
  - {type: revolute, alpha: -0.2, a: -10, theta: 0, d: -10}
