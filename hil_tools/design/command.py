"""scripts/design_controller evaluate|optimize|free|pareto: the controller design of the paper's
section 4 (:mod:`hil_tools.design.synthesis`) on the command line.

* ``evaluate`` - sigma of a controller configuration on the design model, or with ``--graph``
  on the node graph's discrete model (:mod:`airspring_graph.analysis`);
* ``optimize`` - eq. (10) over a static structure, optionally exported as a params file;
* ``free`` - the free H2 synthesis of eq. (11), optionally exported as the node's YAML;
* ``pareto`` - the lines of Fig. 8 and their plot.

Run as ``python -m hil_tools.design.command``.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from airspring_graph import metrics
from hil_tools.design import synthesis as design
from hil_tools.design.model import (
    DESIGN_MEAS,
    SCALE,
    STRUCTURES,
    DesignModel,
    cost,
    design_model,
    evaluate,
)
from hil_tools.design.synthesis import export_state_space, export_static, free_h2, optimize_static
from quarter_car_sim import fitted as fitted_models
from quarter_car_sim.fitted import FittedModels
from quarter_car_sim.models import ParameterError
from quarter_car_sim.models.quarter_car import QuarterCarParams
from suspension_controller.control import (
    PAPER_PREVIEW_GAINS,
    PAPER_SKYHOOK_GAIN_NS_PER_M,
    ControllerParams,
)

#: the controller configurations ``evaluate`` takes
CONTROLLERS = ("passive", "skyhook", "preview", "static")
#: the output limit of the graph model's controller: far beyond any force, the linear model
#: has no saturation
_NO_SATURATION_N = 1e9

#: what a sub-command reports (printed as lines or as JSON)
Output = dict[str, object]
Command = Callable[[argparse.Namespace], Output]


def _controller_gains(name: str, extra: list[str]) -> dict[str, float]:
    """The controller node's gains for ``name`` (passive, skyhook, preview, static), with
    ``--gain NAME=N`` overrides."""
    if name not in CONTROLLERS:
        raise ParameterError(
            f"controller must be passive, skyhook, preview or static, got {name!r}"
        )
    gains = dict(ControllerParams.of_kind(name).gains)
    for item in extra:
        key, _, val = item.partition("=")
        key = key[2:] if key.startswith("k_") else key
        if key not in SCALE:
            raise ParameterError(f"--gain {item!r}: unknown measurement {key!r}")
        gains[key] = float(val)
    return {k: v for k, v in gains.items() if v != 0.0}


def _graph_sigmas(mode: str, ideal_actuator: bool, gains: dict[str, float]) -> dict[str, float]:
    """Sigma of static ``gains`` on the node graph's discrete model (``mode`` sim or hil)."""
    from airspring_graph.analysis import graph_matrices, model_band_std, stationary_std
    from airspring_graph.reference import GraphConfig

    cfg = GraphConfig(
        road="stochastic",
        controller="static",
        mode=mode,
        ideal_actuator=ideal_actuator,
        controller_params=ControllerParams(gains=gains, u_max=_NO_SATURATION_N),
    )
    lti = graph_matrices(cfg)
    st = stationary_std(lti)
    return {
        metrics.BODY_ACC_STD.name: st["ddz_b"],
        metrics.BODY_ACC_STD_0P1_1HZ.name: model_band_std(lti, "ddz_b", 0.1, 1.0),
        metrics.WHEEL_LOAD_STD_REL.name: st["f_w"] / cfg.quarter_car.static_wheel_load_n,
        metrics.COMPRESSION_STD.name: st["z"],
        metrics.ACTUATOR_FORCE_STD.name: st["delta_f_act"],
    }


def _model(args: argparse.Namespace) -> DesignModel:
    """The design model, with the fitted models of ``--actuator-model`` / ``--spring-model``
    in place of the paper's (eq. (8), c_S of Table 2)."""
    f = _fitted(args)
    params = QuarterCarParams(c_s=f.stiffness_n_per_m) if f.stiffness_n_per_m else None
    return design_model(args.ideal_actuator, params, f.g_act)


def _fitted(args: argparse.Namespace) -> FittedModels:
    return fitted_models.load(
        getattr(args, "actuator_model", None),
        getattr(args, "spring_model", None),
        getattr(args, "spring_amplitude_mm", None),
    )


def _models_used(args: argparse.Namespace) -> Output:
    f = _fitted(args)
    return {"models": f.describe() if f.any else "paper: G_Act of eq. (8), c_S = 10 000 N/m"}


def _plugin_gains(spec: str, items: list[str]) -> dict[str, float]:
    """A plugin's law as static gains, from its ``state_space()`` (issue 36): a law without
    states is its D row; a dynamic one is refused (the design model is continuous: run it in
    the graph and read its sigma from the bag)."""
    from suspension_controller.plugin import plugin_spec

    values: dict[str, Any] = {}
    for item in items:
        key, _, raw = item.partition("=")
        values[f"params.{key}"] = yaml.safe_load(raw)
    obj, _ = plugin_spec(spec, values).make()
    form = getattr(obj, "state_space", None)
    if not callable(form):
        raise ParameterError(f"controller plugin {spec}: no state_space() to evaluate")
    ss = form()
    if ss.a.shape[0]:
        raise ParameterError(
            f"controller plugin {spec}: a dynamic law ({ss.a.shape[0]} states); evaluate takes "
            "static laws (run it through the graph: scripts/run_scenario, then analyze_bag)"
        )
    return {n: float(g) for n, g in zip(ss.inputs, ss.d[0], strict=True) if float(g) != 0.0}


def cmd_evaluate(args: argparse.Namespace) -> Output:
    """``evaluate``: sigma of a controller on the design model or (``--graph``) the graph's."""
    if args.plugin:
        gains = _plugin_gains(args.plugin, args.param)
    else:
        gains = _controller_gains(args.controller, args.gain)
    if args.graph:
        if _fitted(args).any:
            raise ParameterError("--graph evaluates the graph's own models; drop the model files")
        out: Output = {**_graph_sigmas(args.graph, args.ideal_actuator, gains)}
    else:
        out = {**evaluate(gains, _model(args)).as_dict(), **_models_used(args)}
    name = f"plugin {args.plugin}" if args.plugin else args.controller
    return {**out, "controller": name, "gains": gains}


def cmd_optimize(args: argparse.Namespace) -> Output:
    """``optimize``: eq. (10) over a static structure; ``--export`` writes a params file."""
    d = optimize_static(args.structure, args.alpha_f, _model(args))
    out: Output = {
        **_models_used(args),
        "structure": args.structure,
        "alpha_f": args.alpha_f,
        "gains": d.gains,
        **d.sigmas.as_dict(),
        "cost": d.cost,
        "binding": list(d.binding),
        "best_start_cost": d.certificate,
        "paper_hil_cost": cost(evaluate(PAPER_PREVIEW_GAINS), args.alpha_f),
        "starts": d.starts,
    }
    if args.structure == "skyhook":
        out["paper_k_dz_b"] = PAPER_SKYHOOK_GAIN_NS_PER_M
    if args.export:
        export_static(d.gains, args.export)
    return out


def cmd_free(args: argparse.Namespace) -> Output:
    """``free``: H2 synthesis of eq. (11); ``--export`` writes the discretized controller."""
    d = free_h2(args.alpha_f, _model(args), args.preview)
    out: Output = {
        **_models_used(args),
        "alpha_f": args.alpha_f,
        "preview": args.preview,
        "controller_order": d.order,
        **d.sigmas.as_dict(),
        "cost": d.cost,
        "binding": list(d.binding),
        "alpha_z": d.alpha_z,
        "alpha_u": d.alpha_u,
        "syntheses": d.syntheses,
    }
    pole = float(max(np.linalg.eigvals(np.atleast_2d(np.asarray(d.controller.A))).real))
    out["controller_max_pole_real"] = pole
    if args.export:
        if pole >= 0:
            raise ParameterError(
                f"the controller itself is unstable (a pole with real part {pole:.3g} 1/s): the "
                "controller node refuses it, since a loop opened by a fault would make it "
                "diverge; choose a larger alpha_F"
            )
        inputs = list(DESIGN_MEAS if args.preview else DESIGN_MEAS[:4])
        export_state_space(d.controller, inputs, args.export)
    return out


def cmd_pareto(args: argparse.Namespace) -> Output:
    """``pareto``: the lines of Fig. 8 (``--json FILE``: every point), plotted to ``--out``."""
    from hil_tools.design import pareto

    names = tuple(args.line) if args.line else None
    data = pareto.pareto_lines(names, initial_points=args.points, max_points=args.max_points)
    if args.json_file:
        Path(args.json_file).write_text(json.dumps(data, indent=1), encoding="utf-8")
    if args.out:
        plot_pareto_file(data, args.out)
    return {
        "lines": {
            name: {
                "points": len(line["points"]),
                "ok": line["check"]["ok"],
                "below_free_line": line.get("below_free_line", []),
                "seconds": line["seconds"],
            }
            for name, line in data["lines"].items()
        },
        "json": args.json_file,
        "plot": args.out,
        "seconds": data["seconds"],
    }


def plot_pareto_file(data: dict[str, object], path: str) -> None:
    """The conflict diagram of ``pareto_lines`` data as a PNG (paper Fig. 8)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hil_tools.design.pareto import plot_conflict, style_conflict_axes

    fig, ax = plt.subplots(figsize=(7, 5.5))
    plot_conflict(ax, data)
    style_conflict_axes(ax, "Pareto lines (cf. paper Fig. 8), road eq. (9) at 100 km/h")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _add_models(p: argparse.ArgumentParser) -> None:
    p.add_argument("--actuator-model", metavar="FILE", help="a fitted G_Act (scripts/identify)")
    p.add_argument("--spring-model", metavar="FILE", help="a fitted air spring: its stiffness")
    p.add_argument(
        "--spring-amplitude-mm", type=float, help="the spring's stiffness at this amplitude"
    )


def _add_evaluate(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    ev = sub.add_parser("evaluate", help="sigma of a controller configuration")
    ev.set_defaults(run=cmd_evaluate)
    ev.add_argument("--controller", default="skyhook", choices=CONTROLLERS)
    ev.add_argument(
        "--gain",
        action="append",
        default=[],
        metavar="NAME=N",
        help=f"static gain, e.g. dz_b={PAPER_SKYHOOK_GAIN_NS_PER_M:g} (N per unit)",
    )
    ev.add_argument(
        "--plugin",
        metavar="SPEC",
        help="a controller plugin (MODULE:CLASS, PATH.py:CLASS or an entry point) whose "
        "state_space() is a static law",
    )
    ev.add_argument(
        "--param", action="append", default=[], metavar="NAME=VALUE", help="the plugin's"
    )
    ev.add_argument("--ideal-actuator", action="store_true")
    _add_models(ev)
    ev.add_argument(
        "--graph",
        choices=("sim", "hil"),
        help="evaluate the node graph's discrete model instead of the design model",
    )
    ev.add_argument("--json", action="store_true")


def _add_optimize(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    op = sub.add_parser("optimize", help="eq. (10) over a static structure")
    op.set_defaults(run=cmd_optimize)
    op.add_argument("--structure", choices=sorted(STRUCTURES), default="skyhook")
    op.add_argument("--alpha-f", type=float, default=0.0, help="weight alpha_F [m/s^2]")
    op.add_argument("--ideal-actuator", action="store_true")
    _add_models(op)
    op.add_argument("--export", metavar="FILE", help="write the gains as a params file")
    op.add_argument("--json", action="store_true")


def _add_free(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    fr = sub.add_parser("free", help="free H2 synthesis of eq. (11)")
    fr.set_defaults(run=cmd_free)
    fr.add_argument("--alpha-f", type=float, default=1.0)
    fr.add_argument("--preview", action="store_true")
    fr.add_argument("--ideal-actuator", action="store_true")
    _add_models(fr)
    fr.add_argument("--export", metavar="FILE", help="write the discretized controller (YAML)")
    fr.add_argument("--json", action="store_true")


def _add_pareto(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    from hil_tools.design.pareto import INITIAL_POINTS, LINES, MAX_POINTS

    pa = sub.add_parser("pareto", help="the lines of Fig. 8 and its plot")
    pa.set_defaults(run=cmd_pareto)
    pa.add_argument("--out", default="pareto.png", help="the plot (PNG); '' for none")
    pa.add_argument("--json", dest="json_file", metavar="FILE", help="every line's points")
    pa.add_argument("--line", action="append", choices=sorted(LINES), help="only these lines")
    pa.add_argument("--points", type=int, default=INITIAL_POINTS, help="first alpha_F grid")
    pa.add_argument(
        "--max-points", type=int, default=MAX_POINTS, help="points per line after refinement"
    )


def parser() -> argparse.ArgumentParser:
    """The command line: one sub-command per ``cmd_*`` function."""
    ap = argparse.ArgumentParser(
        prog="design_controller", description=(design.__doc__ or "").split("\n\n")[0]
    )
    sub = ap.add_subparsers(dest="cmd", required=True)
    for add in (_add_evaluate, _add_optimize, _add_free, _add_pareto):
        add(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    run: Command = args.run
    try:
        out = run(args)
    except ParameterError as exc:
        print(f"design_controller: error: {exc}", file=sys.stderr)
        return 2
    if getattr(args, "json", False):
        print(json.dumps(out, indent=2))
    else:
        for key, val in out.items():
            print(f"{key:28s} {val}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
