"""The crane's operating envelope: the crane at one hoisted length and load, and its modes on a
grid of rope length x load.

A crane file's ``[envelope]`` (:class:`plant.description.Envelope`) gives the range of the
hoisted link (link 1, the rope to the hook) and the loads (:class:`plant.description.Load`: the
link 2 each hangs, and the hook's mass where a load changes it). :func:`configure` makes the
fixed-configuration :class:`~plant.description.Crane` at one point of that envelope (hoisting
keeps link 1's centre-to-lower-pin distance: the hook block's mass moves with the hook);
:func:`envelope_modes` gives the linear modes on a whole grid at once, the 2 x 2 generalized
eigenproblem ``K v = w^2 M v`` of :func:`plant.lagrange.linear_matrices` solved in closed form
for every point, vectorized over the grid.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from .description import Crane, Link, Load

__all__ = ["MAX_GRID_LENGTHS", "EnvelopeModes", "configure", "envelope_modes", "envelope_lengths_m", "resolve_load",
           "envelope_modes_figure", "plot_envelope_modes"]


#: Most hoisted lengths of one grid (:func:`envelope_lengths_m`, ``plant envelope --lengths``).
MAX_GRID_LENGTHS = 10000


def _envelope(crane: Crane):
    if not isinstance(crane, Crane):
        raise ValueError(f"the envelope needs a two-link crane description, got {type(crane).__name__}")
    if crane.envelope is None:
        raise ValueError(f"crane {crane.name!r} has no [envelope] (a hoisted length range and loads: "
                         "docs/crane-file.md)")
    return crane.envelope


def _check_length(crane: Crane, length_m: float) -> float:
    env = _envelope(crane)
    if isinstance(length_m, bool) or not isinstance(length_m, (int, float, np.floating, np.integer)):
        raise ValueError(f"length_m must be a number, got {length_m!r}")
    v = float(length_m)
    if not (math.isfinite(v) and env.contains(v)):
        raise ValueError(f"length_m must lie in the envelope's range [{env.length_min_m:g}, "
                         f"{env.length_max_m:g}] m, got {length_m!r}")
    return v


def resolve_load(crane: Crane, load: Load | str | None) -> Load | None:
    """The :class:`Load` that ``load`` names in the crane's envelope (a Load is returned as it
    is; None stays None: the crane's own link 2).

    Example:
        >>> from plant import preset
        >>> resolve_load(preset("bay"), "beam-2t").mass_kg
        2007.5
    """
    env = _envelope(crane)
    if load is None or isinstance(load, Load):
        return load
    if isinstance(load, str):
        return env.load(load)
    raise ValueError(f"load must be a Load, a load's name or None, got {load!r}")


def _hoisted_link1(crane: Crane, length_m: float, load: Load | None) -> Link:
    l1 = crane.link1
    if l1.cable:
        return Link(length_m=length_m, cable=True, damping_nms=l1.damping_nms, name="link1")
    # the centre keeps its distance to the lower pin: com = com0 + (L - L0), exactly com0 at L0
    com = min(max(l1.com_m + (length_m - l1.length_m), 0.0), length_m)
    mass = l1.mass_kg if load is None or load.link1_mass_kg is None else load.link1_mass_kg
    inertia = l1.inertia_kgm2 if load is None or load.link1_inertia_kgm2 is None else load.link1_inertia_kgm2
    return Link(length_m=length_m, com_m=com, mass_kg=mass, inertia_kgm2=inertia,
                damping_nms=l1.damping_nms, name="link1")


def configure(crane: Crane, length_m: float, load: Load | str | None = None) -> Crane:
    """The fixed-configuration crane at hoisted length ``length_m`` (m) carrying ``load``.

    Parameters
    ----------
    crane : Crane
        A crane with an envelope (``crane.envelope`` not None).
    length_m : float
        Link 1's length, m, within ``[envelope.length_min_m, envelope.length_max_m]``.
    load : Load, str or None
        A :class:`Load`, the name of one of the envelope's loads, or None (the crane's own
        link 2 and hook).

    Returns
    -------
    Crane
        The same crane with link 1 at ``length_m`` (its centre of mass keeping its distance to
        the lower pin; a cable only changes length), link 2 the load's, link 1's mass and
        inertia the load's where it sets them; the envelope is kept, the name says the point
        (``"bay-10m-beam-2t"``).

    Raises
    ------
    ValueError
        No envelope, a length outside it, an unknown load name.

    Examples
    --------
    >>> from plant import preset
    >>> c = configure(preset("bay"), 10.0, "beam-2t")
    >>> c.name, c.link1.length_m, c.link1.com_m, c.link2.mass_kg
    ('bay-10m-beam-2t', 10.0, 9.75, 2007.5)
    """
    length = _check_length(crane, length_m)
    ld = resolve_load(crane, load)
    link1 = _hoisted_link1(crane, length, ld)
    link2 = crane.link2 if ld is None else ld.link2()
    label = "link2" if ld is None else ld.name
    return crane.replace(link1=link1, link2=link2, name=f"{crane.name}-{length:g}m-{label}")


def envelope_lengths_m(crane: Crane, n_lengths: int) -> np.ndarray:
    """``n_lengths`` hoisted lengths evenly spaced over the envelope's range, m (ends included).

    Example:
        >>> from plant import preset
        >>> envelope_lengths_m(preset("bay"), 4).tolist()
        [1.0, 4.0, 7.0, 10.0]
    """
    env = _envelope(crane)
    if (isinstance(n_lengths, bool) or not isinstance(n_lengths, (int, np.integer))
            or not 2 <= n_lengths <= MAX_GRID_LENGTHS):
        raise ValueError(f"the number of lengths must be a whole number in [2, {MAX_GRID_LENGTHS}], "
                         f"got {n_lengths!r}")
    return np.linspace(env.length_min_m, env.length_max_m, int(n_lengths))


@dataclass(frozen=True)
class EnvelopeModes:
    """Linear modes on a grid of hoisted length x load, lowest mode first.

    Attributes
    ----------
    lengths_m : ndarray, shape (n_lengths,)
        The hoisted lengths (link 1), m.
    load_names : tuple of str
        The loads, in grid order (``"link2"``: the crane's own link 2).
    frequencies_hz : ndarray, shape (n_lengths, n_loads, 2)
        Natural frequencies, Hz.
    damping_ratios : ndarray, shape (n_lengths, n_loads, 2)
        Modal damping ratios (the proportional approximation of :class:`plant.lagrange.Modes`).
    mode_ratios : ndarray, shape (n_lengths, n_loads, 2)
        Theta2 / Theta1 in each mode (:class:`plant.lagrange.Modes`).
    participation : ndarray, shape (n_lengths, n_loads, 2)
        Each mode's share of the quasi-static link-1 tilt a trolley acceleration causes (sums to 1
        over the two modes).
    """

    lengths_m: np.ndarray
    load_names: tuple[str, ...]
    frequencies_hz: np.ndarray
    damping_ratios: np.ndarray
    mode_ratios: np.ndarray
    participation: np.ndarray

    def to_dict(self) -> dict:
        """JSON-ready dict: the grid axes and the nested lists ``[length][load][mode]``."""
        return {"lengths_m": self.lengths_m.tolist(), "load_names": list(self.load_names),
                "frequencies_hz": self.frequencies_hz.tolist(),
                "damping_ratios": self.damping_ratios.tolist(),
                "mode_ratios": self.mode_ratios.tolist(),
                "participation": self.participation.tolist()}


def envelope_modes(crane: Crane, lengths_m: Sequence[float] | np.ndarray,
                   loads: Sequence[Load | str | None] | None = None) -> EnvelopeModes:
    """Linear modes of the crane at every hoisted length and load of a grid.

    Each point is ``linear_modes(configure(crane, length, load))``; the 2 x 2 problem is solved
    in closed form for the whole grid at once: ``w^2`` are the roots of
    ``det(K - w^2 M) = 0`` (the larger from the quadratic formula, the smaller as
    ``det K / (det M w_hi^2)``, without cancellation), the mode ratio from the second row of
    ``(K - w^2 M) (1, chi) = 0``.

    Parameters
    ----------
    crane : Crane
        A crane with an envelope.
    lengths_m : array_like, shape (n_lengths,)
        Hoisted lengths, m, each within the envelope.
    loads : sequence of Load, str or None, optional
        The loads (objects, names, or None for the crane's own link 2). Default: the
        envelope's loads, or the crane's own link 2 if the envelope lists none.

    Returns
    -------
    EnvelopeModes

    Examples
    --------
    >>> from plant import preset
    >>> m = envelope_modes(preset("bay"), [1.0, 10.0])
    >>> m.load_names, m.frequencies_hz.shape
    (('empty', 'crate-1t', 'beam-2t'), (2, 3, 2))
    >>> [round(float(f), 4) for f in m.frequencies_hz[1, 0]]
    [0.1585, 0.476]
    """
    env = _envelope(crane)
    lengths = np.asarray(lengths_m, dtype=float)
    if lengths.ndim != 1 or lengths.size == 0:
        raise ValueError("lengths_m must be a non-empty 1-D array of lengths, m")
    for v in lengths:
        _check_length(crane, float(v))
    if loads is None:
        loads = env.loads if env.loads else (None,)
    resolved = [resolve_load(crane, ld) for ld in loads]
    if not resolved:
        raise ValueError("loads must name at least one load")
    l1, g = crane.link1, crane.g_mps2
    own = crane.link2
    m2 = np.array([own.mass_kg if ld is None else ld.mass_kg for ld in resolved])
    c2 = np.array([own.com_m if ld is None else ld.com_m for ld in resolved])
    j2 = np.array([own.inertia_kgm2 if ld is None else ld.inertia_kgm2 for ld in resolved])
    b_b = np.array([own.damping_nms if ld is None else ld.damping_nms for ld in resolved])
    m1 = np.array([l1.mass_kg if ld is None or ld.link1_mass_kg is None else ld.link1_mass_kg
                   for ld in resolved])
    j1 = np.array([l1.inertia_kgm2 if ld is None or ld.link1_inertia_kgm2 is None else ld.link1_inertia_kgm2
                   for ld in resolved])
    L = lengths[:, None]
    if l1.cable:
        c1 = np.zeros_like(L)
    else:
        c1 = np.clip(l1.com_m + (L - l1.length_m), 0.0, L)
    a11 = m1 * c1 ** 2 + j1 + m2 * L ** 2
    a12 = m2 * L * c2
    a22 = np.broadcast_to(m2 * c2 ** 2 + j2, a11.shape)
    k1 = g * (m1 * c1 + m2 * L)
    k2 = np.broadcast_to(g * m2 * c2, a11.shape)
    det = a11 * a22 - a12 ** 2
    tr = k1 * a22 + k2 * a11
    disc = np.sqrt(np.maximum(tr ** 2 - 4.0 * det * k1 * k2, 0.0))
    w2_hi = (tr + disc) / (2.0 * det)
    w2_lo = k1 * k2 / (det * w2_hi)
    w2 = np.stack([w2_lo, w2_hi], axis=-1)
    chi = w2 * a12[..., None] / (k2[..., None] - w2 * a22[..., None])
    w = np.sqrt(w2)
    modal_m = a11[..., None] + 2.0 * a12[..., None] * chi + a22[..., None] * chi ** 2
    participation = (k1[..., None] + k2[..., None] * chi) / (w2 * modal_m)
    modal_c = l1.damping_nms + b_b[None, :, None] * (1.0 - chi) ** 2
    zeta = modal_c / (2.0 * w * modal_m)
    names = tuple("link2" if ld is None else ld.name for ld in resolved)
    return EnvelopeModes(lengths_m=lengths.copy(), load_names=names, frequencies_hz=w / (2.0 * np.pi),
                         damping_ratios=zeta, mode_ratios=chi, participation=participation)


def envelope_modes_figure(modes: EnvelopeModes, title: str = "",
                          grid: EnvelopeModes | None = None):
    """A matplotlib figure of the mode frequencies (Hz) against the hoisted length (m): one line
    per load and mode (mode 1 solid, mode 2 dashed, one colour per load), ``grid``'s points as
    markers. The caller saves or shows it (and closes it: ``matplotlib.pyplot.close(fig)``).

    Example:
        >>> import matplotlib.pyplot as plt
        >>> from plant import preset
        >>> c = preset("bay")
        >>> fig = envelope_modes_figure(envelope_modes(c, envelope_lengths_m(c, 20)))
        >>> [line.get_label() for line in fig.axes[0].get_lines()][:2]
        ['empty, mode 1', 'empty, mode 2']
        >>> plt.close(fig)
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, name in enumerate(modes.load_names):
        color = colors[j % len(colors)]
        for k, style in ((0, "-"), (1, "--")):
            ax.plot(modes.lengths_m, modes.frequencies_hz[:, j, k], style, color=color,
                    label=f"{name}, mode {k + 1}")
            if grid is not None and name in grid.load_names:
                jj = grid.load_names.index(name)
                ax.plot(grid.lengths_m, grid.frequencies_hz[:, jj, k], "o", color=color, markersize=3)
    ax.set_xlabel("hoisted length, link 1 (m)")
    ax.set_ylabel("mode frequency (Hz)")
    ax.set_yscale("log")
    ax.set_title(title or "mode frequencies over the envelope")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def plot_envelope_modes(path: str, modes: EnvelopeModes, title: str = "",
                        grid: EnvelopeModes | None = None) -> int:
    """Write a PNG of :func:`envelope_modes_figure` to ``path``.

    Returns the number of lines drawn (2 x loads).

    Example:
        >>> import tempfile, os
        >>> from plant import preset
        >>> c = preset("bay")
        >>> with tempfile.TemporaryDirectory() as d:
        ...     plot_envelope_modes(os.path.join(d, "e.png"), envelope_modes(c, envelope_lengths_m(c, 20)))
        6
    """
    import matplotlib.pyplot as plt

    fig = envelope_modes_figure(modes, title, grid)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return 2 * len(modes.load_names)
