"""The main job's fft.png: resolved spectra, the identified peaks labelled in Hz."""
from __future__ import annotations

import numpy as np
import pytest


def test_fft_plot_resolves_and_labels_the_table1_modes(tmp_path):
    from hil.e2e_report import _plot_fft
    from plant.identify import identify_signal

    t = np.arange(0, 6.0, 0.005)          # 3.5 s of residual swing after the stop at 2.5 s
    modes = [1.1007, 2.8163]
    th = np.column_stack([np.sin(2 * np.pi * modes[0] * t) + 0.4 * np.sin(2 * np.pi * modes[1] * t),
                          1.2 * np.sin(2 * np.pi * modes[0] * t) - 0.9 * np.sin(2 * np.pi * modes[1] * t)])
    unshaped = {"t_s": t, "theta_deg": th}
    shaped = {"t_s": t, "theta_deg": 0.02 * th}
    labels = _plot_fft(tmp_path / "fft.png", shaped, unshaped, 2.5, modes)
    assert (tmp_path / "fft.png").stat().st_size > 0
    keep = t > 2.5
    expected = [f"{e.freq_hz:.3f} Hz" for link in range(2)
                for e in identify_signal(t[keep], th[keep, link], n_modes=2)]
    assert labels == expected
    found = sorted({float(lbl.split()[0]) for lbl in labels})
    assert found == pytest.approx(modes, abs=0.02)     # both modes resolved, 1 Hz bins would not
