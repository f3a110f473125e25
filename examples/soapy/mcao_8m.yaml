# 8 m MCAO in soapy: four sodium LGS (90 km) on a 20" radius, one NGS tip-tilt sensor, a
# ground mirror and one conjugated to 8 km (9 x 9 each, the high one 10.5 m across), three
# science directions; 400 Hz with fewha's two-step delay. Run both reconstructors with
#   python examples/compare.py soapy examples/soapy/mcao_8m.yaml
simName: null
pupilSize: 64
simOversize: 1.2
nGS: 5
nDM: 2
nSci: 3
nIters: 400
loopTime: 0.0025
loopDelay: 1
reconstructor: MVM
verbosity: 0
saveCMat: False
saveSlopes: False
saveDmCommands: False
saveLgsPsf: False
saveSciPsf: False

Atmosphere:
  scrnNo: 4
  scrnHeights: [0, 5000, 10000, 15000]
  scrnStrengths: [0.5, 0.3, 0.1, 0.1]
  windDirs: [0, 45, 90, 135]
  windSpeeds: [10, 10, 15, 20]
  wholeScrnSize: 512
  r0: 0.16
  L0: [25, 25, 25, 25]
  randomSeed: 7

Telescope:
  telDiam: 8
  obsDiam: 1.1
  mask: circle

WFS:
  0:
    type: ShackHartmann
    GSPosition: [14.14, 14.14]
    GSHeight: 90000
    nxSubaps: 8
    pxlsPerSubap: 10
    subapFOV: 2.5
    wavelength: 600e-9
    removeTT: True
    lgs: {height: 90000}
  1:
    type: ShackHartmann
    GSPosition: [-14.14, 14.14]
    GSHeight: 90000
    nxSubaps: 8
    pxlsPerSubap: 10
    subapFOV: 2.5
    wavelength: 600e-9
    removeTT: True
    lgs: {height: 90000}
  2:
    type: ShackHartmann
    GSPosition: [-14.14, -14.14]
    GSHeight: 90000
    nxSubaps: 8
    pxlsPerSubap: 10
    subapFOV: 2.5
    wavelength: 600e-9
    removeTT: True
    lgs: {height: 90000}
  3:
    type: ShackHartmann
    GSPosition: [14.14, -14.14]
    GSHeight: 90000
    nxSubaps: 8
    pxlsPerSubap: 10
    subapFOV: 2.5
    wavelength: 600e-9
    removeTT: True
    lgs: {height: 90000}
  4:
    type: ShackHartmann
    GSPosition: [0, 10]
    GSHeight: 0
    nxSubaps: 1
    pxlsPerSubap: 16
    subapFOV: 2.0
    wavelength: 1.65e-6

DM:
  0:
    type: Piezo
    nxActuators: 9
    iMatValue: 500
    gain: 0.6
    svdConditioning: 0.05
    closed: True
  1:
    type: Piezo
    altitude: 8000
    diameter: 10.5
    nxActuators: 9
    iMatValue: 500
    gain: 0.6
    svdConditioning: 0.05
    closed: True

Reconstructor:
  type: MVM
  svdConditioning: 0.03

Science:
  0:
    type: PSF
    position: [0, 0]
    FOV: 2.0
    wavelength: 1.65e-6
    pxls: 64
  1:
    type: PSF
    position: [10, 0]
    FOV: 2.0
    wavelength: 1.65e-6
    pxls: 64
  2:
    type: PSF
    position: [0, -10]
    FOV: 2.0
    wavelength: 1.65e-6
    pxls: 64
