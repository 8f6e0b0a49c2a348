# Rigid frictionless contact environment of the end-effector (thesis §4.2, §4.4, §4.5).
# All points and normals are expressed in the frame named by header.frame_id (wam_base).
uint8 NONE = 0          # free motion
uint8 PLANE = 1         # single point contact: frame wam_tip on one plane (§4.4)
uint8 DUAL_WALLS = 2    # dual point contact: the two dumbbell spheres on two walls (§4.5)

std_msgs/Header header
uint8 type
# One entry per contact surface: for PLANE one, for DUAL_WALLS two (sphere 1 on wall 1, sphere 2 on wall 2).
geometry_msgs/Point[] surface_points         # m, a point on each surface
geometry_msgs/Vector3[] surface_normals      # unit outward normal of each surface (pointing into free space)
