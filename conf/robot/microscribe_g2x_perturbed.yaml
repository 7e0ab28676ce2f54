# MicroScribe G2X, perturbed model: seed Table 5.9 (= 5.21).
# Craig's modified DH, seed Eq. 2.10: row i holds (alpha_{i-1}, a_{i-1}, theta_i, d_i).
# Lengths in mm, angles in rad. For a revolute joint theta is the fixed offset theta_off,
# for a prismatic joint d is the fixed offset d_off (seed Eq. 2.1/2.2). Printed 1.5708/3.1416 are pi/2, pi.
name: dh
label: MicroScribe G2X (perturbed model, seed Table 5.9)
convention: modified
units: {length: mm, angle: rad}
joints:
  - {type: revolute, alpha: 0.1, a: 5, theta: -0.2, d: 200.82}
  - {type: revolute, alpha: 1.3705, a: 14.181, theta: 0.2, d: -7.53}
  - {type: revolute, alpha: -0.1006, a: 275.68, theta: -0.1, d: -5.305}
  - {type: revolute, alpha: 1.3121, a: 23.894, theta: 0.25, d: 219.696}
  - {type: revolute, alpha: -1.3731, a: -15.262, theta: -0.2, d: 13.103}
  - {type: fixed, alpha: -1.319, a: 0.16, theta: -0.2, d: -124.163}
