# Override for mcao_8m.yml: fewha instead of SPECULA's own reconstructor, on the same seeds.
# fewha reconstructs two layers at the mirrors' heights (its direct MCAO mode; the Cn2 split
# is the one SPECULA's own MMSE prior uses). With the atmosphere's four layers fitted onto the
# two mirrors over the three science directions (fewha's "mcao-fit", the default without
# layer_heights) the long-exposure Strehl on this file was 0.34 on axis, and the loop
# diverged with 12 PCG iterations. Two finite-element nodes per subaperture side
# (sensor_nodes: 2) model the 8 km mirror's slopes without aliasing its pitch (1.014 m against
# the 1 m subapertures, 0.91 m through the cone) into structure SPECULA's sensors do not see:
# 0.542 / 0.557 / 0.508 against 0.531 / 0.545 / 0.492 with 1, and the loop stays stable with
# 8 iterations (0.541) and gain 0.7 (0.545), where with 1 node it diverges (docs/python.md).
# SPECULA simulates no laser up-link, so the lasers' tilt is information, and SPECULA's own
# reconstructor uses it: so does fewha here (lgs_tip_tilt_blind: false; 0.580 / 0.592 / 0.560
# against 0.542 / 0.557 / 0.509 blind, with the reference slopes measured at the first step).
# On a real telescope, or in a host that models the up-link's jitter, leave the default.
#   specula mcao_8m.yml mcao_8m_fewha.yml --cpu --overrides "{main.root_dir: $PWD/calib/mcao_8m}"
# (needs only the subaperture calibration, mcao_8m_calib_subaps.yml). fewha reads the
# geometry from SPECULA's objects below and outputs absolute commands, so the integrator
# becomes a pure feed-through (gain 1, no integration) keeping its one-step delay.

main_override:
  add_modules:       ['fewha.specula']

remove: ['rec']

fewha:
  class:             'FewhaRec'
  simul_params_ref:  'main'
  pupilstop_ref:     'pupilstop'
  source_list_ref:   ['lgs1', 'lgs2', 'lgs3', 'ngs']
  sensor_list_ref:   ['sh_lgs1', 'sh_lgs2', 'sh_lgs3', 'sh_ngs']
  slopec_list_ref:   ['slopec_lgs1', 'slopec_lgs2', 'slopec_lgs3', 'slopec_ngs']
  dm_list_ref:       ['dm', 'dm2']
  atmo_ref:          'atmo'
  seeing_ref:        'seeing'
  science_list_ref:  ['on_axis', 'sci_ne', 'sci_sw']
  layer_heights:     [0.0, 8000.0]
  layer_fractions:   [0.65, 0.35]
  iterations:        4
  gain:              0.5
  sensor_nodes:      2
  lgs_tip_tilt_blind: false
  inputs:
    in_slopes_list:  ['slopec_lgs1.out_slopes', 'slopec_lgs2.out_slopes', 'slopec_lgs3.out_slopes', 'slopec_ngs.out_slopes']
  outputs:           ['out_modes']

control_override:
  int_gain:          [1.0]
  n_modes:           [181]
  integration:       false
  delay:             1
  inputs:            {delta_comm: 'fewha.out_modes'}
