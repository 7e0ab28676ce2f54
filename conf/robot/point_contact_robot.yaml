# The point-contact robot of Bennett & Hollerbach as used in seed Table 5.1 (true model, joints 1-6),
# converted from m to mm. Its loop-closing transformation (joint 0 of Table 5.1) belongs to the fixed point,
# not the robot: see conf/experiment/point_contact_demo.yaml.
# original (standard) DH, seed Eq. 2.8: A_i = Rz(theta) Tz(d) Tx(a) Rx(alpha).
# Lengths in mm, angles in rad. For a revolute joint theta is the fixed offset theta_off,
# for a prismatic joint d is the fixed offset d_off (seed Eq. 2.1/2.2). Printed 1.5708/3.1416 are pi/2, pi.
name: dh
label: point-contact robot (seed Table 5.1, true model)
convention: standard
units: {length: mm, angle: rad}
joints:
  - {type: revolute, alpha: -0.503, a: -527, theta: 0.12, d: 1722}
  - {type: revolute, alpha: 0.53, a: 0, theta: 0, d: 1000}
  - {type: revolute, alpha: 2.3, a: -330, theta: 0, d: -330}
  - {type: revolute, alpha: -0.9, a: -440, theta: 0, d: 440}
  - {type: revolute, alpha: 1.2, a: -550, theta: 0, d: -660}
  - {type: revolute, alpha: -1.86, a: 911, theta: 1.825, d: -1793}
