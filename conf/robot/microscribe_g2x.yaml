# MicroScribe G2X, true model: seed Table 5.9 (= 5.21); consistent with Table 4.1 to its precision
# (Table 4.1 gives alpha as multiples of pi rounded to 4 digits, e.g. 0.4972 pi; Table 5.9's 1.5621 rad is
# the more precise value and is used). Row 6 is the fixed stylus transform. Joints turn a full 2 pi (5.6.2.2).
# Craig's modified DH, seed Eq. 2.10: row i holds (alpha_{i-1}, a_{i-1}, theta_i, d_i).
# Lengths in mm, angles in rad. For a revolute joint theta is the fixed offset theta_off,
# for a prismatic joint d is the fixed offset d_off (seed Eq. 2.1/2.2). Printed 1.5708/3.1416 are pi/2, pi.
name: dh
label: MicroScribe G2X (true model, seed Table 5.9)
convention: modified
units: {length: mm, angle: rad}
joints:
  - {type: revolute, alpha: 0, a: 0, theta: 0, d: 210.82}
  - {type: revolute, alpha: 1.5705, a: 24.181, theta: 0, d: -22.53}
  - {type: revolute, alpha: -0.0006, a: 260.68, theta: 0, d: -0.305}
  - {type: revolute, alpha: 1.5621, a: 13.894, theta: 0, d: 234.696}
  - {type: revolute, alpha: -1.5731, a: -10.262, theta: 0, d: 8.103}
  - {type: fixed, alpha: -1.569, a: 10.16, theta: 0, d: -134.163}
