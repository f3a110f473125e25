"""SPECULA 1.1.0's ``MultiImCalibrator`` with two of its defects worked around.

- ``outputs['out_intmat_list']`` is a Python list of ``Intmat``, but the class declares it
  ``OutputDesc(Intmat, ...)``, so the ``sanity_check`` that ``LoopControl`` runs after set-up
  raises ``TypeError`` (specula/processing_objects/multi_im_calibrator.py:69-72, :112;
  base_processing_obj.py:518-522). This class declares it as the list it is.
- The calibration directory is joined twice when ``main.root_dir`` is relative
  (multi_im_calibrator.py:54 then :148; simul.py:502-503). This class takes ``simul_params``
  instead of the injected ``data_dir`` (which SPECULA's calibration manager only knows for its
  own class names) and makes ``<root_dir>/im/`` absolute.

The calibration itself is SPECULA's. In a YAML file::

    main:
      add_modules: ['fewha.specula']
    im_calibrator:
      class: 'FixedMultiImCalibrator'
      simul_params_ref: 'main'
      ...                       # MultiImCalibrator's own arguments
"""

from __future__ import annotations

import os

from specula.base_processing_obj import OutputDesc
from specula.data_objects.simul_params import SimulParams
from specula.processing_objects.multi_im_calibrator import MultiImCalibrator


class FixedMultiImCalibrator(MultiImCalibrator):
    """``MultiImCalibrator`` whose list output is declared as a list, writing under the
    absolute ``<root_dir>/im/``."""

    def __init__(
        self,
        simul_params: SimulParams,
        nmodes: int,
        n_inputs: int,
        im_tag: list = None,
        full_im_tag: str = None,
        overwrite: bool = False,
        target_device_idx: int = None,
        precision: int = None,
    ):
        if im_tag is None or isinstance(im_tag, str) or len(im_tag) != n_inputs:
            raise ValueError(f"FixedMultiImCalibrator: im_tag must be a list of {n_inputs} tags, got {im_tag!r}")
        if not full_im_tag:
            raise ValueError("FixedMultiImCalibrator: full_im_tag must be set (SPECULA would save None.fits)")
        data_dir = os.path.join(os.path.abspath(simul_params.root_dir), "im")
        os.makedirs(data_dir, exist_ok=True)
        super().__init__(
            nmodes=nmodes,
            n_inputs=n_inputs,
            data_dir=data_dir,
            im_tag=list(im_tag),
            full_im_tag=full_im_tag,
            overwrite=overwrite,
            target_device_idx=target_device_idx,
            precision=precision,
        )

    @classmethod
    def output_names(cls):
        names = dict(super().output_names())
        names["out_intmat_list"] = OutputDesc(list, "List of per-WFS/sensor interaction matrices")
        return names
