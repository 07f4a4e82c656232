"""A lab's own controller as a plugin (issue 36), without a graph: loading it by name, path
or entry point, its parameters, one path with the built-in laws (a plugin skyhook equals the
built-in to 1e-12 in the offline reference), its faults, and params files into a scenario."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from airspring_graph.reference import simulate
from hil_runtime.loopcore import LoopStatus
from hil_runtime.ticks import Selected
from hil_tools.run.params_files import ParamsFileError, read
from hil_tools.run.reference_config import graph_config
from hil_tools.run.scenario import ScenarioError, apply_overrides, apply_params, named
from quarter_car_sim.models import ParameterError
from suspension_controller.control import ControllerLoop
from suspension_controller.params import controller_config
from suspension_controller.plugin import load_class

SKYHOOK = '''
class Skyhook:
    """The paper's skyhook, u = k dz_B, as a lab would write it."""

    def __init__(self, params):
        self.k = float(params["k"])

    def step(self, k, m):
        return self.k * m.dz_b
'''

FAULTY = """
import math
import time

class Faulty:
    def __init__(self, params):
        if params.get("refuse"):
            raise ValueError("k must be negative")
        self.at = int(params.get("at", 100))
        self.how = params.get("how", "raise")

    def step(self, k, m):
        if k >= self.at:
            if self.how == "raise":
                raise ZeroDivisionError("division by zero in the observer")
            if self.how == "slow":
                t = time.thread_time()
                while time.thread_time() - t < 0.002:
                    pass
                return 0.0
            return math.nan if self.how == "nan" else math.inf
        return -1000.0 * m.dz_b
"""


def _write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _bump(*overrides: str):  # type: ignore[no-untyped-def]
    return apply_overrides(named("bump-skyhook-hil"), ["duration_s=2.0", *overrides])


def _reference(sc) -> dict:  # type: ignore[no-untyped-def]
    return simulate(graph_config(sc), sc.n_ticks)


def _assert_same(a: dict, b: dict, tol: float) -> None:
    for topic, cols in a.items():
        for field, x in cols.items():
            y = b[topic][field]
            if np.asarray(x).dtype.kind in "fc":
                assert np.max(np.abs(np.asarray(x) - np.asarray(y))) <= tol, (topic, field)
            else:
                assert np.array_equal(x, y), (topic, field)


def test_a_plugin_skyhook_in_a_file_equals_the_built_in_skyhook(tmp_path: Path) -> None:
    """The issue's determinism check: the paper's skyhook as a plugin in a file outside the
    repository, through the one path, equals the built-in law to 1e-12 (it is 0 here)."""
    path = _write(tmp_path, "my_skyhook.py", SKYHOOK)
    plugin = _bump(f"controller.plugin={path}:Skyhook", "controller.params.k=-1750")
    assert plugin.node_parameters("controller")["params.k"] == -1750
    got, want = _reference(plugin), _reference(_bump())
    assert np.ptp(want["quarter_car/state"]["ddz_b"]) > 0.1  # the bump moved the car
    _assert_same(got, want, 1e-12)


def test_a_plugin_by_module_name_from_the_working_folder_and_by_entry_point(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _write(tmp_path, "lab_laws.py", SKYHOOK)
    monkeypatch.chdir(tmp_path)
    assert load_class("lab_laws:Skyhook").__name__ == "Skyhook"
    # the example package (examples/lab_controllers, installed by scripts/setup) by its entry
    # point: groundhook with k_ground 0 is the paper's skyhook
    gh = _bump("controller.plugin=groundhook")
    assert gh.node_parameters("controller").get("params.k_ground") is None  # its default
    _assert_same(_reference(gh), _reference(_bump()), 1e-12)
    with pytest.raises(ScenarioError, match="not MODULE:CLASS"):
        _bump("controller.plugin=no_such_law")
    with pytest.raises(ScenarioError, match="cannot import"):
        _bump("controller.plugin=no_such_module:Law")
    with pytest.raises(ScenarioError, match="has no Nope"):
        _bump("controller.plugin=lab_laws:Nope")


def test_a_plugins_parameter_table_is_validated_and_its_gains_retuned(tmp_path: Path) -> None:
    """groundhook declares k_sky and k_ground (unit, range, tunable): a value out of range
    or a name it does not declare is refused before the run; a scheduled change of
    params.k_ground reaches the plugin at its sample, as a built-in gain would."""
    with pytest.raises(ScenarioError, match=r"params\.k_ground"):
        _bump("controller.plugin=groundhook", "controller.params.k_ground=5")
    with pytest.raises(ScenarioError, match="unknown parameter"):
        _bump("controller.plugin=groundhook", "controller.params.k_gnd=-5")
    base = _bump("controller.plugin=groundhook")
    data = base.to_dict()
    data["schedule"] = [{"t": 0.8, "set": {"controller.params.k_ground": -3000.0}}]
    from hil_tools.run.scenario import from_dict

    tuned = _reference(from_dict(data))
    plain = _reference(base)
    u_t, u_p = tuned["actuator/command"]["u_unsat"], plain["actuator/command"]["u_unsat"]
    k = 800  # the change applies from its sample on
    assert np.array_equal(u_t[:k], u_p[:k]) and not np.array_equal(u_t[k:], u_p[k:])


def _loop(tmp_path: Path, **params: object) -> ControllerLoop:
    path = _write(tmp_path, "faulty.py", FAULTY)
    values = {"plugin": f"{path}:Faulty", **{f"params.{k}": v for k, v in params.items()}}
    from airspring_graph import spec

    return ControllerLoop(controller_config(spec.resolve("controller", values)))


def _inputs(dz_b: float) -> dict[str, Selected]:
    return {
        "quarter_car/state": Selected((0.0, dz_b, 0.0, 0.0, 0.0, 0.0), 0, 0),
        "road/preview": Selected((0.0, 0.0, 0.0), 0, 0),
    }


@pytest.mark.parametrize(
    ("how", "message"),
    [
        ("raise", "ZeroDivisionError: division by zero in the observer"),
        ("nan", "returned nan (not a finite force)"),
        ("inf", "returned inf (not a finite force)"),
        ("slow", "its step took 2.0 ms of CPU, longer than the 1 ms period"),
    ],
)
def test_a_plugin_that_fails_stops_its_force_and_says_so_once(
    tmp_path: Path, how: str, message: str
) -> None:
    loop = _loop(tmp_path, at=3, how=how)
    loop.step_budget_s = 1e-3  # the node's in real time
    outs = [loop.compute(k, _inputs(0.1))["actuator/command"] for k in range(6)]
    assert [o["u_act"] for o in outs[:3]] == [-100.0] * 3
    assert all(o["u_act"] == 0.0 and o["status"] == int(LoopStatus.INVALID_INPUT) for o in outs[3:])
    events = loop.take_events()
    (ev,) = [e for e in events if e.key == "controller_fault"]
    assert (
        ev.message
        == f"controller plugin {tmp_path / 'faulty.py'}:Faulty failed at sample 3: {message}"
    )
    assert "\n" not in ev.message
    assert ("Traceback" in loop.fault_traceback) is (how == "raise")


def test_a_constructor_that_refuses_its_parameters_refuses_the_run(tmp_path: Path) -> None:
    path = _write(tmp_path, "faulty.py", FAULTY)
    with pytest.raises(ScenarioError, match="refused its parameters: ValueError: k must be"):
        _bump(f"controller.plugin={path}:Faulty", "controller.params.refuse=true")
    with pytest.raises(ParameterError, match="go together"):
        from airspring_graph import spec

        controller_config(spec.resolve("controller", {"controller": "plugin"}))


def test_params_files_from_the_design_exports_go_into_the_scenario(tmp_path: Path) -> None:
    """design_controller optimize --export writes a ROS params file (``/**``), free --export
    a state-space file: both are taken by --params (and the field params_files)."""
    from hil_tools.design.synthesis import export_static

    static = tmp_path / "gains.yaml"
    export_static({"dz_b": -1661.2, "z_r": -2000.0}, str(static))
    assert read(static) == {
        "controller": {"controller": "static", "k_dz_b": -1661.2, "k_z_r": -2000.0}
    }
    sc = apply_params(named("stochastic-preview-hil"), [static])
    c = sc.node_parameters("controller")
    assert (c["controller"], c["k_dz_b"], c["k_z_r"]) == ("static", -1661.2, -2000.0)
    # --set over the file, and the file's values are the run's own (no params_files saved)
    over = apply_overrides(sc, ["controller.k_dz_b=-1000"])
    assert over.node_parameters("controller")["k_dz_b"] == -1000
    assert "params_files" not in over.to_dict()
    ss = tmp_path / "k.yaml"
    ss.write_text(
        yaml.safe_dump(
            {
                "state_space": {
                    "a": [[0.5]],
                    "b": [[1.0]],
                    "c": [[1.0]],
                    "d": [[0.0]],
                    "inputs": ["dz_b"],
                }
            }
        )
    )
    got = read(ss)
    assert got["controller"]["controller"] == "state_space"
    assert Path(got["controller"]["state_space_file"]) == ss.resolve()
    # the field, relative to the scenario file's folder
    scen = tmp_path / "scen.yaml"
    scen.write_text(
        yaml.safe_dump({**named("bump-passive-hil").to_dict(), "params_files": ["gains.yaml"]})
    )
    from hil_tools.run.scenario import load

    assert load(str(scen)).node_parameters("controller")["controller"] == "static"


@pytest.mark.parametrize(
    ("body", "why"),
    [
        ({"/**": {"ros__parameters": {"k_nothing": 1.0}}}, "no loop node declares"),
        ({"/nowhere": {"ros__parameters": {"k_dz_b": 1.0}}}, "not a loop node"),
        ({"controller": {"k_dz_b": 1.0}}, "no ros__parameters"),
        ([1, 2], "expected a mapping"),
    ],
)
def test_a_params_file_that_does_not_fit_is_refused_by_name(
    tmp_path: Path, body: object, why: str
) -> None:
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(body))
    with pytest.raises(ParamsFileError, match=why):
        read(path)
    with pytest.raises(ScenarioError, match=why):
        apply_params(named("bump-passive-hil"), [path])
    with pytest.raises(ParamsFileError, match="No such file"):
        read(tmp_path / "missing.yaml")


def test_design_controller_evaluates_a_static_plugin_by_its_state_space(
    capsys: pytest.CaptureFixture[str],
) -> None:
    """groundhook's state_space() is its static law: evaluate gives the sigmas of the same
    gains as the built-in (k_ground 0: the paper's skyhook)."""
    import json

    from hil_tools.design.command import main

    assert main(["evaluate", "--plugin", "groundhook", "--json"]) == 0
    got = json.loads(capsys.readouterr().out)
    assert main(["evaluate", "--controller", "skyhook", "--json"]) == 0
    want = json.loads(capsys.readouterr().out)
    assert got["gains"] == {"dz_b": -1750.0} and got["controller"] == "plugin groundhook"
    assert got["body_acc_std_mps2"] == want["body_acc_std_mps2"]
    assert main(["evaluate", "--plugin", "groundhook", "--param", "k_ground=-500", "--json"]) == 0
    mixed = json.loads(capsys.readouterr().out)
    assert mixed["gains"] == {"dz_b": -2250.0, "dz_w": 500.0}


def test_a_nodes_executable_is_checked_and_not_a_parameter() -> None:
    sc = apply_overrides(
        named("bump-skyhook-hil"), ["compose=false", "controller.executable=lab_pkg/my_node"]
    )
    assert sc.executable("controller") == ("lab_pkg", "my_node")
    assert sc.executable("plant") == ("quarter_car_sim", "plant")
    assert "executable" not in sc.node_parameters("controller")
    for bad in ("lab_pkg", "/my_node", "a/b/c"):
        with pytest.raises(ScenarioError, match="PACKAGE/EXECUTABLE"):
            apply_overrides(named("bump-skyhook-hil"), [f"controller.executable={bad}"])
    with pytest.raises(ScenarioError, match="cannot be composed"):
        apply_overrides(sc, ["compose=true"])
