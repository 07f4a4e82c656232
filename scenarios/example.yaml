# A scenario file: the paper's preview controller over an ISO 8608 class C road at 60 km/h,
# with the thermodynamic air spring on the virtual rig.
name: iso-c-preview-hil
description: ISO 8608 class C at 60 km/h, preview control, thermodynamic air spring
duration_s: 20.0
transient_s: 5.0
clock_mode: lockstep
mode: hil
seed: 1
nodes:
  road_preview: {road: iso8608, iso_class: C, speed_mps: 16.67}
  controller: {controller: preview}
  bridge: {spring: thermo}
