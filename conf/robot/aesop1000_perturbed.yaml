# AESOP 1000, perturbed model: seed Table 5.6/5.18 (rules of seed 5.6.3.2: lengths +-15 mm,
# angles +-0.25 rad, fixed offsets too). Values = true + the printed differences.
# original (standard) DH, seed Eq. 2.8: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha).
# Lengths in mm, angles in rad. For a revolute joint theta is the fixed offset theta_off,
# for a prismatic joint d is the fixed offset d_off (seed Eq. 2.1/2.2). Printed 1.5708/3.1416 are pi/2, pi.
name: dh
label: AESOP 1000 (perturbed model, seed Table 5.6)
convention: standard
units: {length: mm, angle: rad}
joints:
  - {type: prismatic, alpha: 0.1, a: 5, theta: -0.2, d: -10, limits: [0.0, 320.0]}
  - {type: revolute, alpha: 0.2, a: 399.44, theta: -0.2, d: -5, limits: [-2.1062, 2.1062]}
  - {type: revolute, alpha: 1.3207963268, a: 62.71, theta: 0.2, d: -5, limits: [-2.7118, 2.7118]}
  - {type: fixed, alpha: 1.3707963268, a: -15, theta: 1.6707963268, d: 10}
  - {type: revolute, alpha: 1.6707963268, a: 5, theta: 3.0415926536, d: 260.7, limits: [-2.3561944902, 2.3561944902]}
  - {type: revolute, alpha: -1.7707963268, a: 7.2, theta: 1.8207963268, d: -10, limits: [-1.5707963268, 1.5707963268]}
  - {type: revolute, alpha: 0.2, a: -5, theta: -1.7707963268, d: -260.42, limits: [-3.1415926536, 3.1415926536]}
