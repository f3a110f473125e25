# Override for ltao_8m.yml: fewha instead of SPECULA's own reconstructor, on the same seeds.
#   specula ltao_8m.yml ltao_8m_fewha.yml --cpu --overrides "{main.root_dir: $PWD/calib/ltao_8m}"
# (needs only the subaperture calibration, ltao_8m_calib_subaps.yml). fewha reads the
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
  dm_list_ref:       ['dm']
  atmo_ref:          'atmo'
  seeing_ref:        'seeing'
  science_list_ref:  ['on_axis']
  iterations:        4
  gain:              0.5
  inputs:
    in_slopes_list:  ['slopec_lgs1.out_slopes', 'slopec_lgs2.out_slopes', 'slopec_lgs3.out_slopes', 'slopec_ngs.out_slopes']
  outputs:           ['out_modes']

control_override:
  int_gain:          [1.0]
  n_modes:           [81]
  integration:       false
  delay:             1
  inputs:            {delta_comm: 'fewha.out_modes'}
