"""Results that were never measured, and the figures a summary carries (issue 30, classes 6,
7 and 10): a figure not measured is None with the reason and a warning, never a number."""

import signal
import warnings

import numpy as np

import fewha


def test_a_summary_carries_the_bad_frames_and_the_settling_unit():
    r = fewha.simulate(fewha.Scenario.preset("ltao-small"), steps=8, progress=False)
    assert r.summary["bad_frames"] == 0
    assert r.summary["settle_steps"] == 2
    assert "settle" not in r.summary
    assert "not_measured" not in r.summary


def test_a_run_interrupted_before_its_long_exposure_measured_nothing():
    def interrupt(*_):
        raise KeyboardInterrupt

    # A settling time longer than the 64 steps after which Python's signals are looked at.
    text = fewha.Scenario.preset("ltao-small").to_toml()
    text = text.replace("settle = 50\n", "settle = 10000\n").replace("steps = 300\n", "steps = 20000\n")
    assert "settle = 10000" in text and "steps = 20000" in text
    scenario = fewha.Scenario.from_toml(text)
    previous = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 1.0)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            r = fewha.simulate(scenario, progress=False, keep_partial=True)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    assert not r.complete
    assert "interrupted" in r.summary["not_measured"]
    probe = r.summary["probes"][0]
    assert probe["strehl"] is None and probe["rms_nm"] is None
    assert any("not measured" in str(w.message) for w in caught), [str(w.message) for w in caught]


def test_overflowing_finite_slopes_are_a_bad_frame():
    s = fewha.Scenario.preset("ltao-small")
    rec = fewha.Reconstructor(s)
    result = rec.step(np.full(s.slope_count, 3e38, dtype=np.float32))
    assert not result.good
    assert np.all(np.isfinite(rec.commands))
