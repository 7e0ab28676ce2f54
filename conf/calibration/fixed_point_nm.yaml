# The seed's technique, faithfully (§5.4.4): metres/radians internally, perturbation identification
# (deep then regular), bounded Nelder-Mead on the mean deviation repeated while it improves > 1 %.
name: fixed_point_nm
perturbation_length_m: 1000.0     # §5.4.4.2 step 3
perturbation_angle_rad: 1.0471975511965976   # pi/3
change_tolerance: 1.0e-9          # relative change of the mean deviation that counts as "changed"
change_floor_m: 1.0e-10           # ... and at least this (float rounding of a 1000 m perturbation)
null_length_m: 1.0e-9             # "roughly 0 m" (deep mode, step 10)
null_angle_rad: 1.0e-9            # "approximately a multiple of 2 pi"
nudge_length_m: 0.01              # non-null value given to null effective lengths
nudge_angle_rad: 0.1              # ... and angles
length_bound_m: 0.02              # +-2 cm around the initial model (§5.4.4.3.1)
angle_bound_rad: 0.3              # +-0.3 rad
improvement_threshold: 0.01       # repeat Nelder-Mead while the mean deviation drops > 1 %
max_optimizations: 30
max_identifications: 10
max_deep_rounds: 10
xatol: 1.0e-10                    # Nelder-Mead tolerances (m / rad, and m for the objective)
fatol: 1.0e-13
max_evaluations_per_parameter: 1000
adaptive: false                   # true: Gao-Han adaptive coefficients (not the seed's)
