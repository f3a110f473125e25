# A MORFEO-like MCAO case in soapy, reduced to run on a laptop CPU in a few minutes:
# 39 m (obstruction 0.28), six sodium LGS (90 km) on a 45" radius, three NGS tip-tilt sensors
# at 60-70", three mirrors at 600, 6500 and 17500 m, five turbulent layers; 500 Hz with fewha's
# two-step delay. Reduced against MORFEO (docs/python.md): LGS 16 x 16 subapertures of
# 2.44 m (MORFEO 68 x 68), 6 detector pixels of 0.2" each; mirrors 17, 9 and 9 actuators
# across (MORFEO 80, 30, 35); five layers (the ESO profile has 35); no noise. Run it with
#   python examples/compare.py soapy examples/soapy/morfeo_like.yaml
simName: null
pupilSize: 96
simOversize: 1.1
nGS: 9
nDM: 3
nSci: 2
nIters: 200
loopTime: 0.002
loopDelay: 1
reconstructor: MVM
verbosity: 0
saveCMat: False
saveSlopes: False
saveDmCommands: False
saveLgsPsf: False
saveSciPsf: False

Atmosphere:
  scrnNo: 5
  scrnHeights: [0, 2000, 6500, 12000, 17500]
  scrnStrengths: [0.55, 0.15, 0.12, 0.1, 0.08]
  windDirs: [0, 60, 120, 200, 300]
  windSpeeds: [6, 8, 12, 20, 15]
  wholeScrnSize: 512
  r0: 0.157
  L0: [25, 25, 25, 25, 25]
  randomSeed: 11

Telescope:
  telDiam: 39
  obsDiam: 10.9
  mask: circle

WFS:
  0:
    type: ShackHartmann
    GSPosition: [0.000, 45.000]
    GSHeight: 90000
    nxSubaps: 16
    pxlsPerSubap: 6
    subapFOV: 1.2
    wavelength: 589e-9
    removeTT: True
    lgs: {height: 90000}
  1:
    type: ShackHartmann
    GSPosition: [38.971, 22.500]
    GSHeight: 90000
    nxSubaps: 16
    pxlsPerSubap: 6
    subapFOV: 1.2
    wavelength: 589e-9
    removeTT: True
    lgs: {height: 90000}
  2:
    type: ShackHartmann
    GSPosition: [38.971, -22.500]
    GSHeight: 90000
    nxSubaps: 16
    pxlsPerSubap: 6
    subapFOV: 1.2
    wavelength: 589e-9
    removeTT: True
    lgs: {height: 90000}
  3:
    type: ShackHartmann
    GSPosition: [0.000, -45.000]
    GSHeight: 90000
    nxSubaps: 16
    pxlsPerSubap: 6
    subapFOV: 1.2
    wavelength: 589e-9
    removeTT: True
    lgs: {height: 90000}
  4:
    type: ShackHartmann
    GSPosition: [-38.971, -22.500]
    GSHeight: 90000
    nxSubaps: 16
    pxlsPerSubap: 6
    subapFOV: 1.2
    wavelength: 589e-9
    removeTT: True
    lgs: {height: 90000}
  5:
    type: ShackHartmann
    GSPosition: [-38.971, 22.500]
    GSHeight: 90000
    nxSubaps: 16
    pxlsPerSubap: 6
    subapFOV: 1.2
    wavelength: 589e-9
    removeTT: True
    lgs: {height: 90000}
  6:
    type: ShackHartmann
    GSPosition: [-44.304, -49.726]
    GSHeight: 0
    nxSubaps: 1
    pxlsPerSubap: 16
    subapFOV: 1.0
    wavelength: 1.65e-6
  7:
    type: ShackHartmann
    GSPosition: [-49.690, 61.802]
    GSHeight: 0
    nxSubaps: 1
    pxlsPerSubap: 16
    subapFOV: 1.0
    wavelength: 1.65e-6
  8:
    type: ShackHartmann
    GSPosition: [66.124, -19.712]
    GSHeight: 0
    nxSubaps: 1
    pxlsPerSubap: 16
    subapFOV: 1.0
    wavelength: 1.65e-6

DM:
  0:
    type: Piezo
    altitude: 600
    diameter: 40.0
    nxActuators: 17
    iMatValue: 500
    gain: 0.4
    svdConditioning: 0.05
    closed: True
  1:
    type: Piezo
    altitude: 6500
    diameter: 44.0
    nxActuators: 9
    iMatValue: 500
    gain: 0.4
    svdConditioning: 0.05
    closed: True
  2:
    type: Piezo
    altitude: 17500
    diameter: 52.0
    nxActuators: 9
    iMatValue: 500
    gain: 0.4
    svdConditioning: 0.05
    closed: True

Reconstructor:
  type: MVM
  svdConditioning: 0.05
  # fewha's options (soapy's own MVM ignores them). The least-squares fit weights the on-axis
  # camera 3 to 1, as MORFEO weights its central directions: 200 frames give K Strehl
  # 0.154 / 0.159 (on axis / 30"), with equal weights 0.137 / 0.178; soapy's MVM, which
  # optimises no direction, 0.159 / 0.119.
  fewha:
    fit_weights: [3, 1]

Science:
  0:
    type: PSF
    position: [0, 0]
    FOV: 0.5
    wavelength: 2.2e-6
    pxls: 64
  1:
    type: PSF
    position: [0, 30]
    FOV: 0.5
    wavelength: 2.2e-6
    pxls: 64
