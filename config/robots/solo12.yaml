# Solo-12 (ODRI), from example-robot-data: a 2.5 kg quadruped with point feet.
name: solo12
urdf: solo_description/robots/solo12.urdf
srdf: solo_description/srdf/solo.srdf
reference_posture: standing
default_friction: 0.7
effectors:
  FL_FOOT: {frame: FL_FOOT, kind: point}
  FR_FOOT: {frame: FR_FOOT, kind: point}
  HL_FOOT: {frame: HL_FOOT, kind: point}
  HR_FOOT: {frame: HR_FOOT, kind: point}
reach:
  max_contact_separation: 0.75
  max_step_length: 0.35
  max_phases: 500
