# The seed's registration (§5.4.6): Nelder-Mead on the mean distance (Eq. 5.14) over
# (dx, dy, dz, phi, theta, psi, s), restarted from its result until it stops improving. The search
# starts at the closed-form (Umeyama) solution and steps the rotation as a rotation vector, away
# from the z-y'-z'' gimbal lock at the identity; the result is reported in the seed's angles.
name: similarity_nm
initial_step_mm: 10.0
initial_step_rad: 0.1
initial_step_scale: 0.01
xatol: 1.0e-10
fatol: 1.0e-12
max_iterations: 20000
max_restarts: 30
restart_tolerance_mm: 1.0e-10
