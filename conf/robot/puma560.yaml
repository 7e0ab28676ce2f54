# PUMA 560, true model: seed Table 5.12 (= 5.24), the Robotics Toolbox model without its pedestal.
# No limits in the model: joints turn a full 2 pi (seed 5.6.2.3).
# original (standard) DH, seed Eq. 2.8: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha).
# Lengths in mm, angles in rad. For a revolute joint theta is the fixed offset theta_off,
# for a prismatic joint d is the fixed offset d_off (seed Eq. 2.1/2.2). Printed 1.5708/3.1416 are pi/2, pi.
name: dh
label: PUMA 560 (true model, seed Table 5.12)
convention: standard
units: {length: mm, angle: rad}
joints:
  - {type: revolute, alpha: 1.5707963268, a: 0, theta: 0, d: 0}
  - {type: revolute, alpha: 0, a: 431.8, theta: 0, d: 0}
  - {type: revolute, alpha: -1.5707963268, a: 20.3, theta: 0, d: 150.05}
  - {type: revolute, alpha: 1.5707963268, a: 0, theta: 0, d: 431.8}
  - {type: revolute, alpha: -1.5707963268, a: 0, theta: 0, d: 0}
  - {type: revolute, alpha: 0, a: 0, theta: 0, d: 0}
