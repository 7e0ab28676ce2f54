# AESOP 1000, true model: seed Table 5.6 (= Table 5.18), joint limits Table 5.4.
# original (standard) DH, seed Eq. 2.8: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha).
# Lengths in mm, angles in rad. For a revolute joint theta is the fixed offset theta_off,
# for a prismatic joint d is the fixed offset d_off (seed Eq. 2.1/2.2). Printed 1.5708/3.1416 are pi/2, pi.
# Joint 4 is the locked revolute joint (Table 5.4 limits 0..0), modelled as fixed.
name: dh
label: AESOP 1000 (true model, seed Table 5.6)
convention: standard
units: {length: mm, angle: rad}
joints:
  - {type: prismatic, alpha: 0, a: 0, theta: 0, d: 0, limits: [0.0, 320.0]}
  - {type: revolute, alpha: 0, a: 384.44, theta: 0, d: 0, limits: [-2.1062, 2.1062]}
  - {type: revolute, alpha: 1.5707963268, a: 52.71, theta: 0, d: 0, limits: [-2.7118, 2.7118]}
  - {type: fixed, alpha: 1.5707963268, a: 0, theta: 1.5707963268, d: 0}
  - {type: revolute, alpha: 1.5707963268, a: 0, theta: 3.1415926536, d: 250.7, limits: [-2.3561944902, 2.3561944902]}
  - {type: revolute, alpha: -1.5707963268, a: 17.2, theta: 1.5707963268, d: 0, limits: [-1.5707963268, 1.5707963268]}
  - {type: revolute, alpha: 0, a: 0, theta: -1.5707963268, d: -275.42, limits: [-3.1415926536, 3.1415926536]}
