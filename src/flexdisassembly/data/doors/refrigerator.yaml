# The default door of `flexdis disassemble`: a refrigerator door lying flat, gasket up,
# on the cell's table (docs/planning.md). Every setting not given here keeps its default
# (src/flexdisassembly/planning/door_config.py); units are SI (m, N, N/m, kg, s, deg).
name: refrigerator

door:
  width: 0.60          # m, along world x
  length: 1.50         # m, along world y
  thickness: 0.06
  seal_inset: 0.03     # door edge to the seal's centreline
  table_height: 0.72

seal:
  # Grasp points: the 4 corners, and each edge cut evenly into the fewest spans of at most
  # `spacing` (here 3 x 0.18 m on the short edges, 8 x 0.18 m on the long ones: 22 points).
  spacing: 0.18
  # Element of each grasp point (the paper's k and preferred direction, local frame:
  # phi > 0 leans over the seal still attached, < 0 back over the part already off).
  # Both inside the paper's operation range O (k 200..700 N/m, phi -30..30 deg).
  straight: {k: 300, phi_deg: -10}
  corner: {k: 550, phi_deg: 20}     # the mitred corner is stiffer and leans forward
  points: []                        # per-point overrides, e.g. - {index: 7, k: 450, phi_deg: 0}
  # Deformable model (--seal deformable)
  radius: 0.006
  mass_per_length: 0.25             # kg/m
  young: 5.0e+6                     # Pa, bending and twisting of the rod
  stretch_stiffness: 50.0           # N, nominal axial stiffness EA of the gasket
  segments_per_span: 2
  stiffness_ratio: 2.0              # attachment: across / along its axis
  seat_stiffness_ratio: 10.0        # attachment: pushing into the door / along its axis
  release_distance: 0.25            # m drawn out along its axis before it lets go
  # Calibration (python studies/door_calibration.py --door refrigerator --write):
  # attachment spring = k * k_scale, axis = phi + phi_offset_deg, so that the pull test
  # recovers the configured element (docs/planning.md has the per-point table).
  k_scale: {straight: 0.8592, corner: 0.973}
  phi_offset_deg: {straight: -7.03, corner: -1.46}

cell:
  standoff: 0.50       # base axis to the grasp points it serves, m
  base_height: 0.15    # robot base above the seal plane, m
  approach_height: 0.10
  retreat_height: 0.15
  base_speed: 0.5
  joint_speed_scale: 0.5
  cartesian_speed: 0.2
  grasp_tolerance: 0.03

process:
  horizon: 50          # control steps (0.2 s) per extraction attempt
  force_limit: 400.0   # N: abort the attempt above this
  retries: 1           # regrasp once, then skip and report
