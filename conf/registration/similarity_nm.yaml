# The seed's registration (§5.4.6): Nelder-Mead on the mean distance (Eq. 5.14) over
# (dx, dy, dz, phi, theta, psi, s), restarted from its result until it stops improving. The search
# starts at the closed-form (Umeyama) solution and steps the rotation as a rotation vector, away
# from the z-y'-z'' gimbal lock at the identity; the result is reported in the seed's angles.
# The parameters not set here keep their declared defaults (sensorbot-list registration); registration.<key>=... sets any.
defaults:
  - /declared/registration/similarity_nm@_here_
  - _self_

name: similarity_nm
