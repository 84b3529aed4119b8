r"""Section 4.2: the two-fingered planar hand of Figure 12 tracks the trajectory (4.2-1).

Reproduces Figure 13 (the position error decays as (4.1-18) predicts), the internal-force
loop (4.1-19), and Figures 14 / 15 (without squeezing the contact forces leave the friction
cones; with 10 units of internal force they stay inside). The scenario is
:class:`planner.control.simulate.PlanarExample`: gravity 9.81 along -y, so the object's weight
must be carried by tangential (frictional) forces, which only the squeeze keeps inside the
cones :math:`\mu f_n \ge |f_t|`, mu = 0.5.
"""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from planner.control.law import Gains
from planner.control.simulate import PlanarExample, Simulation, predicted_error, simulate
from planner.hands.description import load_hand
from planner.hands.kinematics import joint_frames

if TYPE_CHECKING:  # matplotlib is imported where it draws
    from matplotlib.axes import Axes

__all__ = [
    "Section42",
    "animate_section_4_2",
    "mass_error_study",
    "plot_section_4_2",
    "section_4_2",
    "simulate_json",
]

DEFAULT_ERROR = (0.05, -0.05, 0.05)


@dataclass
class Section42:
    """Time series (T,): t, e_p (norm of the pose error (x, y, alpha) of (4.1-7)),
    e_p_predicted (norm of the (4.1-18) solution from the same initial error), e_f (norm of
    the internal-force error (4.1-8)), cone_margin (min over contacts of mu f_n - |f_t|); and
    the full :class:`~planner.control.simulate.Simulation`."""

    t: np.ndarray
    e_p: np.ndarray
    e_p_predicted: np.ndarray
    e_f: np.ndarray
    cone_margin: np.ndarray
    simulation: Simulation

    def to_dict(self) -> dict:
        """The five time series as lists (JSON-ready)."""
        keys = ("t", "e_p", "e_p_predicted", "e_f", "cone_margin")
        return {k: getattr(self, k).tolist() for k in keys}

    def summary(self) -> dict:
        """Headline figures: largest |e_p - prediction| relative to |e_p(0)|, final errors,
        smallest cone margin, largest constraint drift."""
        e0 = self.e_p[0] if self.e_p[0] > 0 else 1.0
        return {
            "max_deviation_rel": float(np.max(np.abs(self.e_p - self.e_p_predicted)) / e0),
            "e_p_final": float(self.e_p[-1]),
            "e_f_max": float(np.max(self.e_f)),
            "cone_margin_min": float(np.min(self.cone_margin)),
            "drift_max": float(np.max(self.simulation.drift)),
        }


def section_4_2(
    internal_force: float = 10.0,
    duration: float = 10.0,
    initial_error: ArrayLike = DEFAULT_ERROR,
    gains: Gains | None = None,
    **kwargs: Any,
) -> Section42:
    """Run the Section 4.2 simulation (:func:`planner.control.simulate.simulate`; extra
    keyword arguments are passed on) and the (4.1-18) prediction.

    Parameters
    ----------
    internal_force : float
        Desired squeeze per contact (the paper's 0 or 10 units).
    duration : float
        Simulated seconds.
    initial_error : array_like, shape (3,)
        Initial pose error (x, y, alpha).
    gains : Gains, optional
        K_p, K_v, K_I of (4.1-9) (defaults 25, 10, 5).

    Returns
    -------
    Section42
    """
    sim = simulate(internal_force, duration, initial_error, gains, **kwargs)
    pred = predicted_error(sim.t, sim.e_p[0], sim.e_p_dot0, sim.gains)
    return Section42(
        t=sim.t,
        e_p=np.linalg.norm(sim.e_p, axis=1),
        e_p_predicted=np.linalg.norm(pred, axis=1),
        e_f=np.abs(sim.e_f),
        cone_margin=sim.margins.min(axis=1),
        simulation=sim,
    )


def simulate_json(
    internal_force: float = 10.0,
    duration: float = 10.0,
    plot: str | None = None,
    animation: str | None = None,
    **kwargs: Any,
) -> dict:
    """One-call entry for ``grasp-planner simulate``: run, optionally write the PNG and the
    GIF, return ``{t, e_p, e_p_predicted, e_f, cone_margin}``."""
    result = section_4_2(internal_force, duration, **kwargs)
    if plot:
        plot_section_4_2(result, plot)
    if animation:
        animate_section_4_2(result, animation)
    return result.to_dict()


def mass_error_study(error: float = 0.1, duration: float = 10.0, **kwargs: Any) -> dict:
    """Robustness of (4.1-9) to model errors: the controller's link and object masses and
    inertias scaled by 1 + error and 1 - error (the plant exact). Returns the
    :meth:`Section42.summary` of each run under keys "exact", "+error", "-error", plus the
    largest |e_p| and |e_f| over the last half of each run ("e_p_late", "e_f_late")."""
    out = {}
    for key, err in (("exact", 0.0), ("+error", error), ("-error", -error)):
        r = section_4_2(duration=duration, mass_error=err, **kwargs)
        late = r.t >= 0.5 * duration
        out[key] = {
            **r.summary(),
            "e_p_late": float(r.e_p[late].max()),
            "e_f_late": float(r.e_f[late].max()),
        }
    return out


def _hand_points(theta: np.ndarray) -> list[np.ndarray]:
    """Polyline (3, 2) per finger: base, elbow, tip, from the hand's kinematics."""
    hand = load_hand("planar-two-finger")
    lines = []
    for F, finger in zip(joint_frames(hand, theta), hand.fingers, strict=True):
        tip = F[-1] @ finger.tip
        lines.append(np.array([F[0][:2, 3], F[1][:2, 3], tip[:2, 3]]))
    return lines


def _draw_scene(ax: Axes, sim: Simulation, k: int, scale: float = 0.06) -> None:
    """Fingers, object, friction cones (green, pointing into the object) and the fingers'
    forces on the object (arrows, green inside the cone, red outside) at sample k."""
    ex: PlanarExample = sim.example
    pose, x = sim.pose[k], sim.x[k].reshape(2, 2)
    for line in _hand_points(sim.theta[k]):
        ax.plot(line[:, 0], line[:, 1], "-o", color="0.3", ms=3, lw=2)
    w = ex.contact_points(pose)
    ax.plot(*(pose[:2] + np.array([w[0], w[1]])).T, color="tab:blue", lw=6, alpha=0.6)
    u = np.array([np.cos(pose[2]), np.sin(pose[2])])
    half = np.arctan(ex.mu)
    for i, sign in enumerate((-1.0, 1.0)):
        c, n = pose[:2] + w[i], sign * u
        for a in (-half, half):
            R = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
            ax.plot(*np.array([c, c + 0.5 * R @ n]).T, color="tab:green", lw=0.8)
        inside = sim.margins[k, i] >= 0
        ax.annotate(
            "",
            xy=c + scale * x[i],
            xytext=c,
            arrowprops={"arrowstyle": "->", "color": "tab:green" if inside else "tab:red"},
        )
    ax.set_aspect("equal")
    ax.set_xlim(-2.2, 2.2)
    ax.set_ylim(-0.3, 2.0)
    ax.set_title(f"t = {sim.t[k]:.2f} s", fontsize=8)


def plot_section_4_2(result: Section42, path: str, snapshots: int = 3) -> None:
    """PNG like Figures 13-15: |e_p| against (4.1-18), |e_f|, the cone margin, and snapshots
    of the hand with the contact forces (red: outside the cone)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    sim = result.simulation
    fig = plt.figure(figsize=(11, 7), dpi=110)
    fig.suptitle(f"Section 4.2, desired internal force {sim.internal_force:g}")
    ax = fig.add_subplot(2, 3, 1)
    ax.semilogy(result.t, result.e_p, label="simulated")
    ax.semilogy(result.t, result.e_p_predicted, "--", label="(4.1-18)")
    ax.set_ylim(bottom=max(1e-9, 1e-6 * result.e_p[0]))
    ax.set(title="Figure 13: |e_p|", xlabel="t (s)")
    ax.legend(fontsize=8)
    ax = fig.add_subplot(2, 3, 2)
    ax.plot(result.t, result.e_f)
    ax.set(title="|e_f| (4.1-19)", xlabel="t (s)")
    ax = fig.add_subplot(2, 3, 3)
    ax.plot(result.t, sim.margins[:, 0], label="contact 1")
    ax.plot(result.t, sim.margins[:, 1], label="contact 2")
    ax.axhline(0.0, color="k", lw=0.6)
    ax.set(title=f"cone margin, x_o,d = {sim.internal_force:g}", xlabel="t (s)")
    ax.legend(fontsize=8)
    for j, k in enumerate(np.linspace(0, len(sim.t) - 1, snapshots + 2)[1:-1].astype(int)):
        _draw_scene(fig.add_subplot(2, snapshots, snapshots + j + 1), sim, k)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def animation_available() -> bool:
    """True if Pillow (for matplotlib's PillowWriter) is installed."""
    return importlib.util.find_spec("PIL") is not None


def animate_section_4_2(result: Section42, path: str, frames: int = 60, fps: int = 15) -> None:
    """GIF of the hand, object, forces and cones (Figures 14 / 15 as a movie). Needs Pillow."""
    if not animation_available():
        raise RuntimeError("the animation needs Pillow (pip install pillow)")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    sim = result.simulation
    fig, ax = plt.subplots(figsize=(5, 3), dpi=80)
    ks = np.linspace(0, len(sim.t) - 1, frames).astype(int)

    def draw(k: int) -> None:
        ax.clear()
        _draw_scene(ax, sim, k)

    FuncAnimation(fig, draw, frames=ks).save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
