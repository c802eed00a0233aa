"""The launch files (launch/*.launch.py, installed under share/nao_cpg/launch) build their launch
descriptions, and name only executables the package installs, parameter files and an RViz view it
ships, launch files beside them and launch arguments they declare. ``launch`` and ``launch_ros`` are
not wheels: where they can be imported (a system ROS) the real ones build the descriptions; here
stand-ins of the few classes the files use record what they are given."""
import ast
import importlib.util
import sys
import types
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAUNCH_FILES = sorted(p.name for p in (ROOT / "launch").glob("*.launch.py"))
EXECUTABLES = {"sim_node", "walk_node", "recorder_node", "replay_node", "cpg_node", "ga_node"}
OTHERS = {("rviz2", "rviz2"), ("robot_state_publisher", "robot_state_publisher")}  # a system ROS's


def _console_scripts() -> set[str]:
    """The executables setup.py installs (its console_scripts, as colcon puts them in lib/nao_cpg)."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    (scripts,) = [n for n in ast.walk(tree) if isinstance(n, ast.Dict)
                  and any(isinstance(k, ast.Constant) and k.value == "console_scripts" for k in n.keys)]
    (entries,) = [v for k, v in zip(scripts.keys, scripts.values) if k.value == "console_scripts"]
    return {ast.literal_eval(e).split("=")[0].strip() for e in entries.elts}


class _Recorded:
    """A stand-in: keeps its arguments."""

    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _Config(_Recorded):  # LaunchConfiguration
    def perform(self, context):
        return context.values[self.args[0]]


class _Share(_Recorded):  # FindPackageShare: the source tree stands for share/nao_cpg
    pass


class _Join(_Recorded):  # PathJoinSubstitution
    pass


def _standins() -> tuple[dict[str, types.ModuleType], list]:
    """The stand-in modules, and the list every stand-in Node made is added to."""
    nodes: list = []

    class Node(_Recorded):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            nodes.append(self)
    mods = {name: types.ModuleType(name) for name in (
        "launch", "launch.actions", "launch.conditions", "launch.substitutions", "launch.event_handlers",
        "launch.events", "launch.launch_description_sources", "launch_ros", "launch_ros.actions",
        "launch_ros.substitutions", "launch_ros.parameter_descriptions")}
    mods["launch"].LaunchDescription = type("LaunchDescription", (_Recorded,), {})
    for name in ("DeclareLaunchArgument", "IncludeLaunchDescription", "OpaqueFunction", "RegisterEventHandler",
                 "EmitEvent"):
        setattr(mods["launch.actions"], name, type(name, (_Recorded,), {}))
    mods["launch.conditions"].IfCondition = type("IfCondition", (_Recorded,), {})
    mods["launch.conditions"].UnlessCondition = type("UnlessCondition", (_Recorded,), {})
    mods["launch.substitutions"].Command = type("Command", (_Recorded,), {})
    mods["launch_ros.parameter_descriptions"].ParameterValue = type("ParameterValue", (_Recorded,), {})
    mods["launch.substitutions"].LaunchConfiguration = _Config
    mods["launch.substitutions"].PathJoinSubstitution = _Join
    mods["launch.event_handlers"].OnProcessExit = type("OnProcessExit", (_Recorded,), {})
    mods["launch.events"].Shutdown = type("Shutdown", (_Recorded,), {})
    mods["launch.launch_description_sources"].PythonLaunchDescriptionSource = type("Source", (_Recorded,), {})
    mods["launch_ros.actions"].Node = Node
    mods["launch_ros.substitutions"].FindPackageShare = _Share
    return mods, nodes


def _load(name: str, modules: dict):
    saved = {k: sys.modules.get(k) for k in modules}
    sys.modules.update(modules)
    try:
        spec = importlib.util.spec_from_file_location(name.replace(".", "_"), ROOT / "launch" / name)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module.generate_launch_description()
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v


def _path(sub) -> Path:
    """A PathJoinSubstitution of FindPackageShare("nao_cpg") and plain parts, in the source tree."""
    assert type(sub).__name__ == "_Join", sub
    share, *parts = sub.args[0]
    assert isinstance(share, _Share) and share.args == ("nao_cpg",)
    return ROOT.joinpath(*parts)


class _Context:
    def __init__(self, values):
        self.values = values


def _walk(name: str, standins: tuple, given: set[str], seen: list) -> None:
    """Check one launch file's description (``given``: the arguments its includer passes); ``seen``
    gets (file, executable) of each node."""
    modules, nodes = standins
    description = _load(name, modules)
    (entities,) = description.args
    declared = {e.args[0]: e.kwargs.get("default_value") for e in entities
                if type(e).__name__ == "DeclareLaunchArgument"}
    assert given <= set(declared), (name, given - set(declared))
    for default in declared.values():
        if type(default).__name__ == "_Join":
            assert _path(default).is_file(), (name, default.args)

    def check(value):
        if isinstance(value, _Config):
            assert value.args[0] in declared, f"{name}: LaunchConfiguration({value.args[0]!r}) is not declared"
        elif type(value).__name__ == "_Join":
            assert _path(value).exists(), (name, value.args)
        elif isinstance(value, dict):
            for v in value.values():
                check(v)
        elif isinstance(value, (list, tuple)):
            for v in value:
                check(v)
        elif isinstance(value, _Recorded):  # a condition, a Command, a ParameterValue: what it is made of
            check(list(value.args) + list(value.kwargs.values()))

    queue = list(entities)
    while queue:
        e = queue.pop(0)
        kind = type(e).__name__
        if kind == "Node":
            package, executable = e.kwargs["package"], e.kwargs["executable"]
            assert (package, executable) in OTHERS or (package == "nao_cpg" and executable in EXECUTABLES
                                                       and executable in _console_scripts()), e.kwargs
            for v in e.kwargs.values():
                check(v)
            seen.append((name, executable))
        elif kind == "IncludeLaunchDescription":
            (source,) = e.args
            included = _path(source.args[0])
            assert included.parent == ROOT / "launch" and included.is_file(), included
            args = dict(e.kwargs.get("launch_arguments", ()))
            check(list(args.values()))
            _walk(included.name, standins, set(args), seen)
        elif kind == "OpaqueFunction":
            values = {k: v for k, v in declared.items() if isinstance(v, str)}
            queue += e.kwargs["function"](_Context(values))
        elif kind == "RegisterEventHandler":
            (handler,) = e.args
            assert any(handler.kwargs["target_action"] is n for n in nodes)
        else:
            assert kind in ("DeclareLaunchArgument", "EmitEvent"), kind
            check(list(e.args) + list(e.kwargs.values()))


@pytest.mark.parametrize("name", LAUNCH_FILES)
def test_a_launch_file_builds_and_names_only_what_the_package_installs(name):
    try:
        import launch_ros  # noqa: F401
    except ImportError:
        pass
    else:
        description = _load(name, {})
        assert type(description).__name__ == "LaunchDescription"
        return
    seen: list = []
    _walk(name, _standins(), set(), seen)
    executables = [e for _, e in seen]
    sim = ["sim_node", "robot_state_publisher", "rviz2"]
    expected = {"sim.launch.py": sim, "walk.launch.py": sim + ["walk_node"], "cpg_walk.launch.py": sim + ["cpg_node"],
                "record.launch.py": sim + ["walk_node", "recorder_node"],
                "ga.launch.py": ["sim_node", "cpg_node", "sim_node", "cpg_node", "ga_node"]}[name]
    assert sorted(executables) == sorted(expected), executables


def test_the_ga_launch_ends_when_ga_node_exits_and_gives_each_worker_its_namespace():
    modules, _ = _standins()
    description = _load("ga.launch.py", modules)
    (entities,) = description.args
    (opaque,) = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    actions = opaque.kwargs["function"](_Context({"workers": "3", "teach_bag": "", "output_dir": "ga",
                                                  "ga_params": "ga.yaml"}))
    nodes = [a for a in actions if type(a).__name__ == "Node"]
    (ga,) = [n for n in nodes if n.kwargs["executable"] == "ga_node"]
    assert [n.kwargs["namespace"] for n in nodes if n is not ga] == ["/w0", "/w0", "/w1", "/w1", "/w2", "/w2"]
    assert ga.kwargs["parameters"][1]["workers"] == ["/w0", "/w1", "/w2"]
    (handler,) = [a for a in actions if type(a).__name__ == "RegisterEventHandler"]
    (on_exit,) = handler.args
    assert on_exit.kwargs["target_action"] is ga
    (shutdown,) = on_exit.kwargs["on_exit"]
    assert type(shutdown.kwargs["event"]).__name__ == "Shutdown"
    with pytest.raises(ValueError, match="workers must be >= 1"):
        opaque.kwargs["function"](_Context({"workers": "0", "teach_bag": "", "output_dir": "ga", "ga_params": "x"}))
