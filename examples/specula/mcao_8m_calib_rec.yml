# Calibration override for mcao_8m.yml: SPECULA's own reconstructor. Every actuator of both
# mirrors (81 + 100 command inputs) is pushed and pulled by 50 nm (2 x 181 steps, no
# atmosphere, no noise, no delay); MultiImCalibrator stacks the four sensors' interaction
# matrices and MultiDmRecCalibrator (fewha.specula) inverts the stack with SPECULA's MMSE
# reconstructor and a block-diagonal prior from each mirror's influence functions (r0 0.16 m,
# L0 25 m; the ground mirror carries 0.65 of the turbulence, the 8 km one 0.35). FixedMultiImCalibrator (fewha.specula) is SPECULA's
# MultiImCalibrator with its list output declared as a list and an absolute output folder
# (two 1.1.0 defects).
#
# RecCalibrator's noise_cov: SPECULA's MMSE combines an interaction matrix per nm of command
# with a prior in rad^2 at 500 nm (compute_ifs_covmat), so the noise variance it takes is
# (slope units)^2 x (2 pi / 500 nm)^2: 2e-12 is a slope noise of about 1e-4 units, a light
# regularisation that keeps the actuators the sensors barely see in check (tuned on this
# file: 2e-10 and above bias the loop, 2e-14 lets the corners wander).

main_override:
  total_time:        0.905                 # 362 steps = 181 modes x push, pull
  add_modules:       ['fewha.specula']

pushpull:
  class:             'PushPullGenerator'
  nmodes:            181
  amp:               50.0                  # [nm]
  constant_amp:      true
  outputs:           ['output']

prop_override:
  inputs:
    atmo_layer_list:   []
    common_layer_list: ['pupilstop', 'dm.out_layer', 'dm2.out_layer']

dm_override:
  sign:              1
  inputs:            {in_command: 'pushpull.output'}

dm2_override:
  sign:              1

dm2_slicer_override:
  inputs:            {in_value: 'pushpull.output'}

ccd_lgs1_override: {photon_noise: false, readout_noise: false}
ccd_lgs2_override: {photon_noise: false, readout_noise: false}
ccd_lgs3_override: {photon_noise: false, readout_noise: false}
ccd_ngs_override:  {photon_noise: false, readout_noise: false}

im_calibrator:
  class:             'FixedMultiImCalibrator'
  simul_params_ref:  'main'
  nmodes:            181
  n_inputs:          4
  im_tag:            ['mcao_8m_im_lgs1', 'mcao_8m_im_lgs2', 'mcao_8m_im_lgs3', 'mcao_8m_im_ngs']
  full_im_tag:       'mcao_8m_im'
  overwrite:         true
  inputs:
    in_slopes_list:   ['slopec_lgs1.out_slopes', 'slopec_lgs2.out_slopes', 'slopec_lgs3.out_slopes', 'slopec_ngs.out_slopes']
    in_commands_list: ['pushpull.output', 'pushpull.output', 'pushpull.output', 'pushpull.output']
  outputs:           ['out_intmat_full', 'out_intmat_list']

rec_calibrator:
  class:             'MultiDmRecCalibrator'
  simul_params_ref:  'main'
  rec_tag:           'mcao_8m_rec'
  overwrite:         true
  dm_list_ref:       ['dm', 'dm2']
  dm_weights:        [0.65, 0.35]
  r0:                0.16
  L0:                25.0
  noise_cov:         2.0e-12               # see above
  inputs:            {in_intmat: 'im_calibrator.out_intmat_full'}

remove: ['atmo', 'rec', 'control', 'psf', 'psf_ne', 'psf_sw']
