r"""Example 3-8 and Figure 11: the planar two-fingered hand of Figure 12.

Point contacts with friction at :math:`(\pm r, 0)`, finger spacing r = 1, links
l1 = l2 = 1. The object moves vertically with constant orientation (alpha = 0), which
leaves one degree of freedom, :math:`\theta_{11}`, with :math:`\theta_{12} = \pi -
2\theta_{11}`, :math:`\theta_{21} = \pi - \theta_{11}`, :math:`\theta_{22} = \theta_{12}`.
The measures (3.1-4), (3.1-5) and PM (3.1-6) are maximised over :math:`\theta_{11}`.

docs/errata.md, erratum 3: the last entry of (3.1-10) reads :math:`-\cos(\theta_{21} -
\theta_{22})`, the derivative of the second finger's forward kinematics; "mu_r" in the
text is the twist-space measure mu_t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from planner.contacts import contact_frames
from planner.errors import InputError
from planner.grasp import grasp_map
from planner.quality import performance_measure, singular_value_measures

__all__ = ["Figure11", "example_3_8_grasp_map", "example_3_8_hand_jacobian", "figure_11"]

GAMMAS = (0.5, 0.75)


def example_3_8_grasp_map(r: float = 1.0) -> np.ndarray:
    """G of (3.1-7), built by :func:`planner.grasp.grasp_map` from the two contacts.

    Contact 1 at (r, 0), contact 2 at (-r, 0), inward normals towards the centre.
    Returns shape (3, 4).
    """
    points = np.array([[r, 0.0], [-r, 0.0]])
    return grasp_map(points, contact_frames(-points), "pcwf")


def finger_angles(theta11: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(theta11, theta12, theta21, theta22) on the vertical-motion constraint of Example 3-8."""
    theta11 = np.asarray(theta11, dtype=float)
    theta12 = np.pi - 2.0 * theta11
    return theta11, theta12, np.pi - theta11, theta12


def example_3_8_hand_jacobian(
    theta11: np.ndarray, alpha: float = 0.0, l1: float = 1.0, l2: float = 1.0
) -> np.ndarray:
    r"""J_h of (3.1-8) to (3.1-10) (with docs/errata.md, erratum 3 applied), for a stack of
    :math:`\theta_{11}`.

    Returns shape (..., 4, 4).
    """
    t11, t12, t21, t22 = finger_angles(theta11)
    c, s = np.cos(alpha), np.sin(alpha)
    finger1 = np.stack(
        [
            np.stack([-l1 * np.sin(t11) - l2 * np.sin(t11 + t12), -l2 * np.sin(t11 + t12)], -1),
            np.stack([l1 * np.cos(t11) + l2 * np.cos(t11 + t12), l2 * np.cos(t11 + t12)], -1),
        ],
        -2,
    )
    finger2 = np.stack(
        [
            np.stack([-l1 * np.sin(t21) - l2 * np.sin(t21 - t22), l2 * np.sin(t21 - t22)], -1),
            np.stack([l1 * np.cos(t21) + l2 * np.cos(t21 - t22), -l2 * np.cos(t21 - t22)], -1),
        ],
        -2,
    )
    J1 = np.array([[c, -s], [s, c]]) @ finger1
    J2 = np.array([[-c, s], [-s, -c]]) @ finger2
    J_h = np.zeros((*np.shape(theta11), 4, 4))
    J_h[..., :2, :2], J_h[..., 2:, 2:] = J1, J2
    return J_h


def measures(theta11: float | np.ndarray) -> dict[str, np.ndarray]:
    """mu_t, mu_w (3.1-4), (3.1-5) and PM for gamma in GAMMAS at each theta11 (rad)."""
    theta11 = np.asarray(theta11, dtype=float)
    m = singular_value_measures(example_3_8_grasp_map(), example_3_8_hand_jacobian(theta11))
    out = {"mu_t": m["mu_t_minmax"], "mu_w": m["mu_w_minmax"]}
    for gamma in GAMMAS:
        out[f"pm_{gamma:g}"] = performance_measure(out["mu_t"], out["mu_w"], gamma)
    return out


@dataclass(frozen=True)
class Figure11:
    """Figure 11 on a grid, with the grid maxima and the continuous maxima (degrees)."""

    theta11_deg: np.ndarray
    curves: dict[str, np.ndarray]
    grid_argmax_deg: dict[str, float]
    continuous_argmax_deg: dict[str, float]
    continuous_max: dict[str, float]

    def to_dict(self) -> dict:
        return {
            "theta11_deg": self.theta11_deg.tolist(),
            "curves": {k: v.tolist() for k, v in self.curves.items()},
            "grid_argmax_deg": self.grid_argmax_deg,
            "continuous_argmax_deg": self.continuous_argmax_deg,
            "continuous_max": self.continuous_max,
        }


def figure_11(step_deg: float = 6.0) -> Figure11:
    """Reproduce Figure 11 on the grid 0, step, ..., 90 degrees (the paper's grid is 6)."""
    if not 0 < step_deg <= 90:
        raise InputError(f"step_deg: must lie in (0, 90], got {step_deg}")
    grid = np.arange(0.0, 90.0 + 1e-9, step_deg)
    curves = measures(np.radians(grid))
    grid_argmax = {k: float(grid[np.argmax(v)]) for k, v in curves.items() if k != "mu_w"}
    cont_arg, cont_max = {}, {}
    for key in grid_argmax:

        def objective(t: float, key: str = key) -> float:
            return -float(measures(t)[key])

        best = minimize_scalar(
            objective,
            bounds=(1e-6, np.pi / 2),
            method="bounded",
            options={"xatol": 1e-10},
        )
        cont_arg[key], cont_max[key] = float(np.degrees(best.x)), float(-best.fun)
    return Figure11(grid, curves, grid_argmax, cont_arg, cont_max)


def plot_figure_11(fig11: Figure11, path: str) -> None:
    """Draw the curves of Figure 11 to an image file (format from the suffix)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fine = np.linspace(0.0, 90.0, 361)
    curves = measures(np.radians(fine))
    labels = {
        "mu_t": r"$\mu_t$ (3.1-4)",
        "mu_w": r"$\mu_w$ (3.1-5)",
        "pm_0.5": r"PM, $\gamma=0.5$",
        "pm_0.75": r"PM, $\gamma=0.75$",
    }
    fig, ax = plt.subplots(figsize=(7, 4.5), dpi=120)
    for key, label in labels.items():
        (line,) = ax.plot(fine, curves[key], label=label)
        ax.plot(fig11.theta11_deg, fig11.curves[key], "o", ms=3, color=line.get_color())
        if key in fig11.continuous_argmax_deg:
            ax.axvline(fig11.continuous_argmax_deg[key], color=line.get_color(), lw=0.6, ls=":")
    ax.set_xlabel(r"$\theta_{11}$ (degrees)")
    ax.set_ylabel("measure")
    ax.set_xlim(0, 90)
    ax.set_title("Example 3-8 / Figure 11: quality measures and PM versus $\\theta_{11}$")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
