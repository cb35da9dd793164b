# A small test door: 0.30 m x 0.50 m, 6 grasp points (4 corners, 2 on the long edges).
# Used by the tests; everything else as the refrigerator door.
name: small

door:
  width: 0.30
  length: 0.50
  thickness: 0.04
  seal_inset: 0.03
  table_height: 0.72

seal:
  spacing: 0.25
  straight: {k: 300, phi_deg: -10}
  corner: {k: 550, phi_deg: 20}
  stretch_stiffness: 50.0
  segments_per_span: 2
  release_distance: 0.25
  k_scale: {straight: 0.8554, corner: 0.9833}       # python studies/door_calibration.py --door small --write
  phi_offset_deg: {straight: -8.23, corner: -1.51}

process:
  horizon: 50
  force_limit: 400.0
  retries: 1
