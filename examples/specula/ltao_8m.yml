# 8 m LTAO in SPECULA 1.1.0: three sodium LGS (90 km, cone effect) on a 10" radius, one
# natural star for tip-tilt (1 x 1 Shack-Hartmann, 5" off axis), one ground zonal mirror of
# 9 x 9 actuators (square grid, circ_geom false), 400 Hz, 4 layers at 0/5/10/15 km, r0 0.16 m
# (seeing 0.629" at 500 nm), fixed seeds, a long-exposure PSF at 1.65 um on axis.
#
# This file is the loop with SPECULA's own reconstructor (an MMSE MVM of the stacked
# interaction matrix of the four sensors, then an integrator of gain 0.5). ltao_8m_fewha.yml swaps it for
# fewha on the same seeds. The calibration files come from the two calibration overrides:
#   specula ltao_8m.yml ltao_8m_calib_subaps.yml --cpu --overrides "{main.root_dir: $PWD/calib/ltao_8m}"
#   specula ltao_8m.yml ltao_8m_calib_rec.yml    --cpu --overrides "{main.root_dir: $PWD/calib/ltao_8m}"
#   specula ltao_8m.yml                          --cpu --overrides "{main.root_dir: $PWD/calib/ltao_8m}"
#   specula ltao_8m.yml ltao_8m_fewha.yml        --cpu --overrides "{main.root_dir: $PWD/calib/ltao_8m}"
# (an absolute root_dir: SPECULA 1.1.0's MultiImCalibrator joins a relative one twice), or
# all at once from Python: fewha.specula.run("examples/specula/ltao_8m.yml", "specula" | "fewha").
#
# Timing: the propagation reads the mirror one step late (dm.out_layer:-1) and the integrator
# delays one more step, so the command computed from frame k's slopes is in place for the
# measurement of frame k+2 (fewha's two-step delay model; an impulse checks it in
# fewha-py/tests/test_specula.py). The detectors integrate one step (dt = time_step).

main:
  class:             'SimulParams'
  root_dir:          './calib/ltao_8m'     # overridden by fewha.specula.run with an absolute path
  pixel_pupil:       64                    # pupil sampling: 0.125 m per pixel
  pixel_pitch:       0.125
  total_time:        0.75                  # 300 steps
  time_step:         0.0025                # 400 Hz
  zenithAngleInDeg:  0.0

seeing:
  class:             'WaveGenerator'
  constant:          0.629                 # ["] at 500 nm: r0 = 0.16 m
  outputs:           ['output']

wind_speed:
  class:             'WaveGenerator'
  constant:          [10.0, 10.0, 15.0, 20.0]
  outputs:           ['output']

wind_direction:
  class:             'WaveGenerator'
  constant:          [0.0, 45.0, 90.0, 135.0]
  outputs:           ['output']

on_axis:
  class:             'Source'
  polar_coordinates: [0.0, 0.0]            # [arcsec, degrees]
  magnitude:         8
  wavelengthInNm:    1650

lgs1: &LGS
  class:             'Source'
  polar_coordinates: [10.0, 0.0]
  height:            90000                 # [m] sodium layer: cone effect
  magnitude:         7
  wavelengthInNm:    589
lgs2: { <<: *LGS, polar_coordinates: [10.0, 120.0] }
lgs3: { <<: *LGS, polar_coordinates: [10.0, 240.0] }

ngs:
  class:             'Source'
  polar_coordinates: [5.0, 90.0]
  magnitude:         9
  wavelengthInNm:    1650

pupilstop:
  class:             'Pupilstop'
  simul_params_ref:  'main'
  obs_diam:          0.1375                # 1.1 m central obstruction

atmo:
  class:             'AtmoEvolution'
  simul_params_ref:  'main'
  L0:                25
  heights:           [0.0, 5000.0, 10000.0, 15000.0]
  Cn2:               [0.5, 0.3, 0.1, 0.1]
  fov:               25.0                  # [arcsec] full field covered by the layers
  pixel_phasescreens: 512
  seed:              7
  inputs:
    seeing:          'seeing.output'
    wind_speed:      'wind_speed.output'
    wind_direction:  'wind_direction.output'
  outputs:           ['layer_list']

prop:
  class:             'AtmoPropagation'
  simul_params_ref:  'main'
  source_dict_ref:   ['on_axis', 'lgs1', 'lgs2', 'lgs3', 'ngs']
  inputs:
    atmo_layer_list:   ['atmo.layer_list']
    common_layer_list: ['pupilstop', 'dm.out_layer:-1']
  outputs:           ['out_on_axis_ef', 'out_lgs1_ef', 'out_lgs2_ef', 'out_lgs3_ef', 'out_ngs_ef']

# --- laser guide star sensors: 8 x 8 subapertures of 8 x 8 pixels, 0.4"/pixel, a 1" spot ---
# (the launcher's Gaussian spot keeps the centre of gravity linear: a diffraction-limited
# spot on 0.4" pixels would give the sensor a gain that changes with the correction)
launcher:
  class:             'LaserLaunchTelescope'
  spot_size:         1.0                   # [arcsec] FWHM

sh_lgs1: &LGS_SH
  class:             'SH'
  wavelengthInNm:    589
  subap_on_diameter: 8
  subap_npx:         8
  sensor_pxscale:    0.4
  subap_wanted_fov:  3.2
  fov_ovs_coeff:     1.0
  laser_launch_tel_ref: 'launcher'
  inputs:            {in_ef: 'prop.out_lgs1_ef'}
  outputs:           ['out_i']
sh_lgs2: { <<: *LGS_SH, inputs: {in_ef: 'prop.out_lgs2_ef'} }
sh_lgs3: { <<: *LGS_SH, inputs: {in_ef: 'prop.out_lgs3_ef'} }

ccd_lgs1: &LGS_CCD
  class:             'CCD'
  simul_params_ref:  'main'
  size:              [64, 64]
  dt:                0.0025
  bandw:             20
  photon_noise:      true
  readout_noise:     true
  readout_level:     1.0
  quantum_eff:       0.3
  photon_seed:       11
  readout_seed:      12
  inputs:            {in_i: 'sh_lgs1.out_i'}
  outputs:           ['out_pixels']
ccd_lgs2: { <<: *LGS_CCD, photon_seed: 21, readout_seed: 22, inputs: {in_i: 'sh_lgs2.out_i'} }
ccd_lgs3: { <<: *LGS_CCD, photon_seed: 31, readout_seed: 32, inputs: {in_i: 'sh_lgs3.out_i'} }

slopec_lgs1: &LGS_SLOPEC
  class:             'ShSlopec'
  subapdata_object:  'ltao_8m_lgs_subaps'
  inputs:            {in_pixels: 'ccd_lgs1.out_pixels'}
  outputs:           ['out_slopes', 'out_subapdata']
slopec_lgs2: { <<: *LGS_SLOPEC, inputs: {in_pixels: 'ccd_lgs2.out_pixels'} }
slopec_lgs3: { <<: *LGS_SLOPEC, inputs: {in_pixels: 'ccd_lgs3.out_pixels'} }

# --- natural-star tip-tilt sensor: 1 x 1 subaperture of 40 x 40 pixels, 0.025"/pixel ---
# (Nyquist-sampled at 1.65 um, so that its gain does not depend on the spot's Strehl)
sh_ngs:
  class:             'SH'
  wavelengthInNm:    1650
  subap_on_diameter: 1
  subap_npx:         40
  sensor_pxscale:    0.025
  subap_wanted_fov:  1.0
  inputs:            {in_ef: 'prop.out_ngs_ef'}
  outputs:           ['out_i']

ccd_ngs:
  class:             'CCD'
  simul_params_ref:  'main'
  size:              [40, 40]
  dt:                0.0025
  bandw:             300
  photon_noise:      true
  readout_noise:     true
  readout_level:     1.0
  quantum_eff:       0.3
  photon_seed:       41
  readout_seed:      42
  inputs:            {in_i: 'sh_ngs.out_i'}
  outputs:           ['out_pixels']

slopec_ngs:
  class:             'ShSlopec'
  subapdata_object:  'ltao_8m_ngs_subaps'
  inputs:            {in_pixels: 'ccd_ngs.out_pixels'}
  outputs:           ['out_slopes', 'out_subapdata']

# --- SPECULA's own reconstructor and integrator ---
rec:
  class:             'Modalrec'
  recmat_object:     'ltao_8m_rec'
  inputs:
    in_slopes_list:  ['slopec_lgs1.out_slopes', 'slopec_lgs2.out_slopes', 'slopec_lgs3.out_slopes', 'slopec_ngs.out_slopes']
  outputs:           ['out_modes']

control:
  class:             'Integrator'
  int_gain:          [0.5]
  n_modes:           [81]
  delay:             1                     # + dm.out_layer:-1: a two-step delay
  inputs:            {delta_comm: 'rec.out_modes'}
  outputs:           ['out_comm']

# --- the ground mirror: 9 x 9 thin-plate-spline actuators on a square grid ---
dm_ifunc:
  class:             'IFunc'
  type_str:          'zonal'
  n_act:             9
  circ_geom:         false
  npixels:           64
  obsratio:          0.1375

dm:
  class:             'DM'
  simul_params_ref:  'main'
  ifunc_ref:         'dm_ifunc'
  height:            0
  inputs:            {in_command: 'control.out_comm'}
  outputs:           ['out_layer']

psf:
  class:             'PSF'
  simul_params_ref:  'main'
  wavelengthInNm:    1650
  nd:                4
  start_time:        0.125                 # the long exposure starts after 50 steps
  inputs:            {in_ef: 'prop.out_on_axis_ef'}
  outputs:           ['out_psf', 'out_sr', 'out_int_psf']
