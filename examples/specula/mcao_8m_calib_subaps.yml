# Calibration override for mcao_8m.yml: the valid subapertures of the LGS and NGS sensors
# (SPECULA's ShSubapCalibrator on a flat wavefront; a subaperture is valid above half the
# brightest one's flux). One step, no atmosphere and no mirror.

main_override:
  total_time:        0.0025

lgs_subaps:
  class:             'ShSubapCalibrator'
  subap_on_diameter: 8
  energy_th:         0.5
  output_tag:        'mcao_8m_lgs_subaps'
  overwrite:         true
  inputs:            {in_i: 'sh_lgs1.out_i'}

ngs_subaps:
  class:             'ShSubapCalibrator'
  subap_on_diameter: 1
  energy_th:         0.5
  output_tag:        'mcao_8m_ngs_subaps'
  overwrite:         true
  inputs:            {in_i: 'sh_ngs.out_i'}

prop_override:
  inputs:
    atmo_layer_list:   []
    common_layer_list: ['pupilstop']

remove: ['atmo', 'ccd_lgs1', 'ccd_lgs2', 'ccd_lgs3', 'ccd_ngs', 'slopec_lgs1', 'slopec_lgs2', 'slopec_lgs3',
         'slopec_ngs', 'rec', 'control', 'dm', 'dm2', 'dm2_slicer', 'psf', 'psf_ne', 'psf_sw']
