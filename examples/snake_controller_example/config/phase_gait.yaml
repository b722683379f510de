# Settings of the example plugin snake_controller_example/phase_gait (read through
# controller.plugin_config; every key is optional, its default is the value here).
amplitude_rad: 0.6        # joint amplitude a [rad]
waves: 1.0                # body waves T along the n links [-]
omega_radps: -0.5         # angular frequency omega [rad/s]; < 0 moves head first
kp_Nm_per_rad: 5.0        # joint PD proportional gain Kp [N m/rad]
kd_Nms_per_rad: 0.5       # joint PD derivative gain Kd [N m s/rad]
heading_gain: 0.1         # steering offset per radian of heading error k_psi [-]
max_offset_rad: 0.25      # limit of the steering offset |beta| [rad]
