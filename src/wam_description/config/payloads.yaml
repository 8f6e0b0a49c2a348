# End-effector payloads mounted on the tool plate of link 4 (thesis §4.5.1, Fig. 4.10, C.3).
# Units SI. Positions are in the frame named by each entry. The thesis gives no drawings of
# the probes; the geometry below is ours, chosen so that the part of the payload beyond the
# JR3 sensing reference has the mass and first moment the thesis identified (Eqs. C.3.2-C.3.5):
#   m = 0.200 kg, m*CoM = (0, 0, 0.00405) kg*m in the jr3_sensor frame.
# Both probes share those numbers, so one gravity compensation serves either.

jr3_sensor:
  # JR3 67M25-class 6-axis sensor bolted to the tool plate; its reference point (frame
  # jr3_sensor) is the geometric centre of the sensor (Fig. C.4), axes parallel to the plate.
  offset_from_tool_plate: [0.0, 0.0, 0.0127]     # half of the 25.4 mm sensor thickness
  robot_side:                                    # mounting half of the sensor, rigid with link 4
    parts:
      - {name: jr3_body, shape: cylinder, radius: 0.0335, length: 0.0127, mass: 0.15,
         center: [0.0, 0.0, -0.00635]}           # in the jr3_sensor frame

payloads:
  pawn:
    # Vertical probe ending in a small Teflon ball; wam_tip is the lowest point of the ball.
    parts:                                       # in the jr3_sensor frame
      - {name: pawn_base, shape: cylinder, radius: 0.03, length: 0.016, mass: 0.1529,
         center: [0.0, 0.0, 0.008]}
      - {name: pawn_stem_and_ball, shape: cylinder, radius: 0.006, length: 0.084, mass: 0.0471,
         center: [0.0, 0.0, 0.060017]}
    tip: [0.0, 0.0, 0.102]                       # frame wam_tip, in the jr3_sensor frame
    contact_spheres: []
  dumbbell:
    # Nylon beam across the probe axis with a Teflon sphere at each end (dual contact, §4.5).
    # wam_tip is the centre of the beam (the "centre of rod" of Eq. 4.5.1).
    parts:                                       # in the jr3_sensor frame
      - {name: dumbbell_adapter, shape: cylinder, radius: 0.03, length: 0.01, mass: 0.078,
         center: [0.0, 0.0, 0.005]}
      - {name: dumbbell_beam, shape: cylinder_x, radius: 0.0083, length: 0.24, mass: 0.0598,
         center: [0.0, 0.0, 0.03]}
      - {name: dumbbell_sphere1, shape: sphere, radius: 0.015, mass: 0.0311,
         center: [0.12, 0.0, 0.03]}
      - {name: dumbbell_sphere2, shape: sphere, radius: 0.015, mass: 0.0311,
         center: [-0.12, 0.0, 0.03]}
    tip: [0.0, 0.0, 0.03]
    contact_spheres:                             # frames wam_dumbbell_sphere1/2: sphere centres
      - {center: [0.12, 0.0, 0.03], radius: 0.015}
      - {center: [-0.12, 0.0, 0.03], radius: 0.015}
