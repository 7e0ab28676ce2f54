# Stanford Arm, true model: seed Table 5.15 (= 5.27): the Robotics Toolbox model with a3 = 0 and a
# 263 mm tool offset d6. Prismatic range 1 m (seed 5.6.2.4), judged as 0..1000 mm; revolute joints a full 2 pi.
# original (standard) DH, seed Eq. 2.8: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha).
# Lengths in mm, angles in rad. For a revolute joint theta is the fixed offset theta_off,
# for a prismatic joint d is the fixed offset d_off (seed Eq. 2.1/2.2). Printed 1.5708/3.1416 are pi/2, pi.
name: dh
label: Stanford Arm (true model, seed Table 5.15)
convention: standard
units: {length: mm, angle: rad}
joints:
  - {type: revolute, alpha: -1.5707963268, a: 0, theta: 0, d: 412}
  - {type: revolute, alpha: 1.5707963268, a: 0, theta: 0, d: 154}
  - {type: prismatic, alpha: 0, a: 0, theta: -1.5707963268, d: 0, limits: [0.0, 1000.0]}
  - {type: revolute, alpha: -1.5707963268, a: 0, theta: 0, d: 0}
  - {type: revolute, alpha: 1.5707963268, a: 0, theta: 0, d: 0}
  - {type: revolute, alpha: 0, a: 0, theta: 0, d: 263}
