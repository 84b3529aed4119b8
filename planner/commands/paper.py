"""The paper's results from the command line (Li, Hsu & Sastry 1987): ``reproduce`` (Figure 11,
the measures of Example 3-8 versus theta_11, as a table, JSON or a plot; Figures 5 and 6 as
JSON) and ``simulate`` (Section 4.2: the coordinated control law (4.1-9) on a planar
two-fingered hand, summarised, as JSON, a plot or a GIF).
"""

from __future__ import annotations

import argparse

from planner.commands.common import UsageError, _print_json


def _reproduce(args: argparse.Namespace) -> None:
    if args.figure == "figure-11":
        from planner.reproduce.figure11 import figure_11, plot_figure_11

        fig = figure_11(args.step)
        if args.plot:
            plot_figure_11(fig, args.plot)
        if args.json:
            _print_json(fig.to_dict())
            return
        print("Example 3-8 / Figure 11 (Li, Hsu & Sastry 1987): measures versus theta_11")
        print(f"{'theta11':>8} {'mu_t':>8} {'mu_w':>8} {'PM(0.5)':>8} {'PM(0.75)':>9}")
        for i, theta in enumerate(fig.theta11_deg):
            row = [fig.curves[k][i] for k in ("mu_t", "mu_w", "pm_0.5", "pm_0.75")]
            print(f"{theta:8.1f} " + " ".join(f"{v:8.4f}" for v in row))
        for key, label in (
            ("mu_t", "mu_t"),
            ("pm_0.5", "PM gamma=0.5"),
            ("pm_0.75", "PM gamma=0.75"),
        ):
            print(
                f"max {label:<14} grid {fig.grid_argmax_deg[key]:5.1f} deg   continuous "
                f"{fig.continuous_argmax_deg[key]:7.3f} deg (value {fig.continuous_max[key]:.4f})"
            )
        if args.plot:
            print(f"plot written to {args.plot}")
        return
    from planner.reproduce.figures import figure_5, figure_6

    result = {"figure-5": figure_5, "figure-6": figure_6}[args.figure]()
    _print_json(result)


def _simulate(args: argparse.Namespace) -> None:
    from planner.reproduce.section42 import (
        animate_section_4_2,
        animation_available,
        plot_section_4_2,
        section_4_2,
    )

    if not args.duration > 0:
        raise UsageError(f"--duration must be positive, got {args.duration}")
    if args.animation and not animation_available():
        raise UsageError("--animation needs Pillow (pip install pillow)")
    result = section_4_2(args.internal_force, args.duration)
    if args.plot:
        plot_section_4_2(result, args.plot)
    if args.animation:
        animate_section_4_2(result, args.animation)
    if args.json:
        _print_json(result.to_dict())
        return
    s = result.summary()
    print("Section 4.2 (Li, Hsu & Sastry 1987): planar two-fingered hand, law (4.1-9)")
    print(f"internal force {args.internal_force:g}, {args.duration:g} s simulated")
    print(
        f"|e_p|: initial {result.e_p[0]:.4g}, final {s['e_p_final']:.3g}; largest deviation "
        f"from (4.1-18) {s['max_deviation_rel']:.2e} of the initial error"
    )
    print(f"|e_f| largest {s['e_f_max']:.3g}; constraint drift {s['drift_max']:.1e}")
    inside = "inside" if s["cone_margin_min"] >= 0 else "OUTSIDE at times"
    print(f"smallest cone margin mu f_n - |f_t| = {s['cone_margin_min']:.4g} ({inside})")


def add_parser(subparsers: argparse._SubParsersAction) -> None:
    """Add ``reproduce`` and ``simulate``, their flags and help, to the subcommands
    ``subparsers`` of :func:`planner.cli.build_parser`."""
    _add_reproduce_parser(subparsers)
    _add_simulate_parser(subparsers)


def _add_reproduce_parser(subparsers: argparse._SubParsersAction) -> None:
    """``reproduce``: the figure, and Figure 11's plot, JSON and grid step."""
    reproduce = subparsers.add_parser("reproduce", help="reproduce a figure of the paper")
    reproduce.add_argument("figure", choices=["figure-11", "figure-5", "figure-6"])
    reproduce.add_argument("--plot", metavar="FILE.png", help="figure-11: write the plot")
    reproduce.add_argument("--json", action="store_true", help="figure-11: print JSON")
    reproduce.add_argument(
        "--step", type=float, default=6.0, help="figure-11: grid step in degrees (the paper's is 6)"
    )
    reproduce.set_defaults(run=_reproduce)


def _add_simulate_parser(subparsers: argparse._SubParsersAction) -> None:
    """``simulate``: the squeeze, the duration, and the plot, animation or JSON."""
    simulate = subparsers.add_parser("simulate", help="Section 4.2: the coordinated control law")
    simulate.add_argument(
        "--internal-force",
        type=float,
        default=10.0,
        metavar="F",
        help="desired squeeze per contact (the paper's 0 or 10 units)",
    )
    simulate.add_argument(
        "--duration", type=float, default=10.0, metavar="T", help="simulated seconds"
    )
    simulate.add_argument("--plot", metavar="FILE.png", help="write the plot (Figures 13-15)")
    simulate.add_argument("--animation", metavar="FILE.gif", help="write a GIF (needs Pillow)")
    simulate.add_argument("--json", action="store_true", help="print the time series as JSON")
    simulate.set_defaults(run=_simulate)
