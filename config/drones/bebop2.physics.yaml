# Parrot Bebop 2: physical parameters of the simulated quadrotor (cinecopter_ros.sim.params.QuadrotorParams).
# The thesis (Rousseau 2019, ch. 2) gives the model but NO physical numbers (notes §1.10, §6.1). Every value below is
# from a public source named in its comment, or marked ESTIMATED with the reasoning. Units SI, rotor speeds rad/s.
# Thesis frames for the geometry: body FRD, rotor 1 front-left, 2 front-right, 3 rear-right, 4 rear-left (2.95).
mass: 0.500            # kg. Parrot spec (500 g with battery); same value in Silano, Oppido, Iannelli, "Software-in-the-loop
                       # simulation for improving flight control system design: a quadrotor case study", IEEE SMC 2019,
                       # as used by iff-gsc/LADAC-Examples-Data LADAC_params/Bebop2/copter_params_Bebop2.m
inertia: [0.00192, 0.00185, 0.00334]   # kg m^2, principal J_x, J_y, J_z. Source: Silano et al. 2019 (via LADAC file above)
geometry:
  lx: 0.088            # m, |x| of the rotor hubs. Source: LADAC copter_params_Bebop2.m (bx = 0.088)
  ly: 0.115            # m, |y| of the rotor hubs (asymmetric arms, thesis §2.6 intro). Source: same file (by = 0.115)
  lz: 0.0              # m, rotor plane height w.r.t. G (FRD, + down). ESTIMATED: 0 (same file: propeller z = 0)
  rotor_configuration: W4   # thesis Remark 8: the Bebop 2 tilts its rotors about the arms (W4)
  tilt_deg: 5.0        # ESTIMATED: the thesis gives no angle (§1.10); a small "industrial" tilt (§2.6.3 studies 0-40 deg)
  rotor1_sense: ccw    # thesis §2.6.2: Bebop 2 is X4-CCW (Bebop 1 is CW)
rotor:
  thrust_coefficient: 1.7195e-6   # N/(rad/s)^2, t = k omega^2 (2.47). Source: LADAC indiCeProp_params_bebop2.m (param.k)
  torque_coefficient: 1.7506e-8   # N m/(rad/s)^2, tau = k omega^2. Source: same file (param.d)
  inertia: 1.1e-5      # kg m^2, J_p. Source: LADAC copter_params_Bebop2.m (copter.prop.I); J_p/J_x ~ 6e-3, consistent
                       # with the thesis' "up to 3 orders of magnitude" below the body inertia (App. B, Assumption 6)
motor:
  natural_frequency: 60.0   # rad/s, varpi of the 2nd-order ESC model (2.92). ESTIMATED: ~30 ms rise of a small BLDC with
                            # an RPM-closed-loop ESC (the thesis gives none)
  damping: 0.8              # xi of (2.92). ESTIMATED
  min_speed: 330.0          # rad/s idle. ESTIMATED from the thesis' minimum mass-normalized thrust 1.5 m/s^2 (§3.5.3)
                            # with the k above: sqrt(1.5*0.5/4/1.7195e-6) = 330
  max_speed: 1350.0         # rad/s (~12 900 rpm). ESTIMATED from the thesis' maximum thrust 25 m/s^2 (§3.5.3):
                            # sqrt(25*0.5/4/1.7195e-6) = 1348
drag:
  translational: [0.10, 0.10, 0.15]  # N/(m/s), c_u, c_v, c_w of (2.79). ESTIMATED: body S*C_D = 0.018 m^2 * 1.3 (LADAC
                                     # file above) linearized near 5 m/s gives 0.07; rotor drag/blade flapping (thesis
                                     # §2.4.2, ref. [89]) adds a comparable linear term
  rotational: [2.0e-4, 2.0e-4, 2.0e-4]  # N m/(rad/s), c_p, c_q, c_r. ESTIMATED (small; lumps rotor damping)
camera:
  offset: [0.09, 0.0, 0.0]   # m, camera optical centre in FLU body axes. ESTIMATED from the Bebop 2 nose camera
gimbal:
  kind: electronic           # thesis §5.4.3: fixed fisheye + digital stabilization (EIS), no dynamics
  cone_half_angle_deg: 60.0  # optical-axis cone about x_D that the EIS crop can reach. ESTIMATED: Parrot spec lens is a
                             # 180 deg fisheye; a ~60 deg crop leaves ~60 deg of axis travel (thesis gives none, §4.7)
zoom:
  rate_max: 1.0              # 1/s, magnification rate limit. ESTIMATED (digital crop zoom)
autopilot:
  fusion_method: projected_yaw   # thesis §5.4.2: method 1 is kept for the Bebop 2
  max_ground_angle_deg: 40.0     # safety clamp of the commanded thrust direction (plans respect 30 deg, §1.2.3)
