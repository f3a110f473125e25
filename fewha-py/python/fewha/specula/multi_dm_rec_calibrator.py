"""An MMSE reconstructor calibration over several SPECULA mirrors (MCAO).

SPECULA 1.1.0's ``RecCalibrator`` builds its MMSE prior from one DM (``dm_ref``), and its
plain inverse is an unregularised ``pinv`` (``Intmat.pseudo_invert`` ignores the modes to
drop), which an MCAO interaction matrix (two mirrors that both make the low orders, actuators
no sensor sees) cannot take. This object makes the same MMSE reconstructor from SPECULA's own
functions with a block-diagonal prior: each mirror's influence-function covariance
(``compute_ifs_covmat``) for its share ``dm_weights`` of the turbulence
(``r0_i = r0 * w_i^(-3/5)``), then ``compute_mmse_reconstructor``. Like ``RecCalibrator`` it
inverts the interaction matrix at ``finalize`` and saves a ``Recmat`` to ``<root_dir>/rec/``.

``noise_cov`` is in the units SPECULA's MMSE mixes: slope units squared times
``(2 pi / 500 nm)^2`` (``compute_ifs_covmat`` returns rad^2 at 500 nm while the interaction
matrix is per nm of command), as for ``RecCalibrator``'s ``noise_cov``.
"""

from __future__ import annotations

import os

import numpy as np

from specula import cpuArray
from specula.base_processing_obj import BaseProcessingObj, InputDesc
from specula.connections import InputValue
from specula.data_objects.intmat import Intmat
from specula.data_objects.recmat import Recmat
from specula.data_objects.simul_params import SimulParams
from specula.lib.mmse_reconstructor import compute_mmse_reconstructor
from specula.lib.modal_base_generator import compute_ifs_covmat


class MultiDmRecCalibrator(BaseProcessingObj):
    """SPECULA's MMSE reconstructor with a block-diagonal prior over ``dm_list``'s mirrors."""

    def __init__(
        self,
        simul_params: SimulParams,
        rec_tag: str,
        dm_list: list,
        r0: float,
        L0: float,
        noise_cov: float,
        dm_weights: list = None,
        overwrite: bool = False,
        target_device_idx: int = None,
        precision: int = None,
    ):
        super().__init__(target_device_idx=target_device_idx, precision=precision)
        if not dm_list:
            raise ValueError("MultiDmRecCalibrator: dm_list must name the mirrors of the interaction matrix")
        weights = list(dm_weights) if dm_weights is not None else [1.0 / len(dm_list)] * len(dm_list)
        if len(weights) != len(dm_list) or min(weights) <= 0:
            raise ValueError(f"MultiDmRecCalibrator: dm_weights must be {len(dm_list)} positive values, got {dm_weights}")
        if not noise_cov > 0:
            raise ValueError(f"MultiDmRecCalibrator: noise_cov must be positive, got {noise_cov}")
        self.simul_params = simul_params
        self.dms = list(dm_list)
        self.weights = [float(w) for w in weights]
        self.r0, self.L0, self.noise_cov = float(r0), float(L0), float(noise_cov)
        self.overwrite = overwrite
        self.data_dir = os.path.join(os.path.abspath(simul_params.root_dir), "rec")
        self.rec_path = os.path.join(self.data_dir, rec_tag if rec_tag.endswith(".fits") else rec_tag + ".fits")
        if os.path.exists(self.rec_path) and not overwrite:
            raise FileExistsError(f"MultiDmRecCalibrator: {self.rec_path} exists (set overwrite: true)")
        self.inputs["in_intmat"] = InputValue(type=Intmat)

    @classmethod
    def input_names(cls):
        return {"in_intmat": InputDesc(Intmat, "Interaction matrix of all the mirrors' inputs, in dm_list order")}

    @classmethod
    def output_names(cls):
        return {}

    def prior(self) -> np.ndarray:
        """The block-diagonal covariance (rad^2 at 500 nm) of every mirror's inputs."""
        blocks = []
        pitch = float(self.simul_params.pixel_pitch)
        for dm, w in zip(self.dms, self.weights):
            basis = dm.modal_ifunc(target_device_idx=self.target_device_idx, precision=self.precision)
            size = basis.mask_inf_func.shape[0] * pitch
            blocks.append(cpuArray(compute_ifs_covmat(
                basis.mask_inf_func, size, basis.influence_function, self.r0 * w ** (-3.0 / 5.0), self.L0,
                oversampling=2, xp=self.xp, dtype=self.dtype,
            )))
        n = sum(b.shape[0] for b in blocks)
        prior = np.zeros((n, n))
        at = 0
        for b in blocks:
            prior[at : at + b.shape[0], at : at + b.shape[0]] = b
            at += b.shape[0]
        return prior

    def finalize(self):
        im = self.local_inputs["in_intmat"].intmat
        prior = self.prior()
        if prior.shape[0] != im.shape[1]:
            raise ValueError(
                f"MultiDmRecCalibrator: the interaction matrix has {im.shape[1]} inputs, the mirrors {prior.shape[0]}"
            )
        rec = compute_mmse_reconstructor(
            self.to_xp(im), self.to_xp(prior), self.xp, self.dtype, noise_variance=[self.noise_cov],
        )
        os.makedirs(self.data_dir, exist_ok=True)
        Recmat(rec, target_device_idx=self.target_device_idx).save(self.rec_path, overwrite=self.overwrite)
