"""Every mistake in a crane URDF or its input map is one line naming the element, exit 2.

The URDFs are the shipped crane or the user's gantry of ``tests/data`` with one thing broken. The
file is checked (strict XML, yourdfpy, the tree, the crane's structure) before Pinocchio sees it,
and urdfdom's own C++ messages never reach the terminal.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import one_error_line

from crane_sim.errors import ScenarioError
from crane_sim.io.scenario import load_scenario
from crane_sim.model.parameters import DEFAULT_URDF
from crane_sim.model.urdf import pinocchio_model, read_urdf

REPO = Path(__file__).resolve().parent.parent
CRANE = (REPO / "models" / "crane.urdf").read_text()
GANTRY = (REPO / "tests" / "data" / "my_gantry.urdf").read_text()
GANTRY_INPUTS = (
    '[crane.inputs]\nF_x = "bridge"\nF_y = "cart"\nM_w = { joint = "hoist", winch_radius = 0.15 }\n'
)


def scenario_error(tmp_path: Path, urdf: str | None, crane: str = "", urdf_path: str = "") -> str:
    """The one-line error of a scenario whose [crane] holds ``crane`` and the URDF text ``urdf``."""
    if urdf is not None:
        (tmp_path / "crane.urdf").write_text(urdf)
    where = urdf_path or "crane.urdf"
    path = tmp_path / "case.toml"
    path.write_text(f'[crane]\nurdf = "{where}"\n{crane}', encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    return message


def without_transmissions(text: str) -> str:
    return text[: text.index("  <transmission")] + "</robot>\n"


CASES = {
    "truncated XML": (CRANE[: CRANE.index('<joint name="s"')], "", "is not well-formed XML"),
    "not a robot": ("<sdf version='1.6'/>", "", "its root element is 'sdf', not <robot>"),
    "bad number": (
        CRANE.replace('<mass value="10.0"/>', '<mass value="ten"/>'),
        "",
        "link 'trolley' <inertial> <mass>: value = 'ten' is not a number",
    ),
    "origin not finite": (  # urdfdom would reject it, in its own words
        CRANE.replace('<origin xyz="0 0 0.1" rpy="0 0 0"/>', '<origin xyz="0 0 inf" rpy="0 0 0"/>'),
        "",
        "link 'trolley' <visual> <origin> xyz = '0 0 inf' must be 3 finite numbers",
    ),
    "origin with two numbers": (
        CRANE.replace('<origin xyz="0 0 0.1" rpy="0 0 0"/>', '<origin xyz="0 0.1" rpy="0 0 0"/>'),
        "",
        "link 'trolley' <visual> <origin> xyz = '0 0.1' must be 3 finite numbers",
    ),
    "hoist written upwards": (
        CRANE.replace(
            '<axis xyz="0 0 -1"/>\n    <limit lower="0.3" upper="9.8"',
            '<axis xyz="0 0 1"/>\n    <limit lower="-9.8" upper="-0.3"',
        ),
        "",
        "the hoist 'l' moves it along [0.0, 0.0, 1.0] (world), not down along gravity [0, 0, -1]; "
        'write its axis down the rope, from the suspension point to the load: <axis xyz="0 0 -1"/>'
        ' with <limit lower="0.3" upper="9.8">',
    ),
    # issue 10: each was exit 0 with a wrong answer (Pinocchio takes them, or drops a NaN mass)
    "negative inertia": (
        CRANE.replace('izz="480.0"', 'izz="-480.0"'),
        "",
        "link 'bridge': <inertia> has principal moments [-480, 10, 470] kg·m²; they must be >= 0",
    ),
    "inertia against the triangle inequality": (
        CRANE.replace('ixx="10.0"', 'ixx="5.0"'),
        "",
        "[5, 470, 480] kg·m²; they must be >= 0 and <= 1e+09 kg·m² and each at most the sum",
    ),
    "infinite inertia": (
        CRANE.replace('izz="480.0"', 'izz="inf"'),
        "",
        "link 'bridge': <inertia> must be finite, got izz = inf",
    ),
    "overflowing axis": (  # was a second stderr line: numpy's overflow warning
        CRANE.replace('<axis xyz="1 0 0"/>', '<axis xyz="1e308 1e308 0"/>', 1),
        "",
        "joint 's': <axis xyz> [1e+308, 1e+308, 0.0] has no direction (its length is inf",
    ),
    "NaN mass": (
        CRANE.replace('<mass value="500.0"/>', '<mass value="nan"/>'),
        "",
        "link 'bridge': <mass value> must be >= 0 and <= 1e+07 kg, got nan",
    ),
    "mass without a value": (  # yourdfpy read it as 0 kg: the bridge weighed nothing
        CRANE.replace('<mass value="500.0"/>', "<mass/>"),
        "",
        "link 'bridge' <inertial> has <mass> without a value; write <mass value=\"...\"/> in kg",
    ),
    "inertial without a mass": (
        CRANE.replace('<mass value="10.0"/>', ""),
        "",
        "link 'trolley' <inertial> has no <mass>; write <mass value=\"...\"/> in kg",
    ),
    "inertia without an entry": (
        CRANE.replace('iyy="470.0" ', ""),
        "",
        "link 'bridge' <inertial> has <inertia> without iyy; write <inertia ixx=\"...\" ixy=",
    ),
    "mass value empty": (  # yourdfpy: "could not convert string to float: ''", naming nothing
        CRANE.replace('<mass value="10.0"/>', '<mass value=""/>'),
        "",
        "link 'trolley' <inertial> <mass>: value = '' is not a number",
    ),
    "negative mass": (
        CRANE.replace('<mass value="10.0"/>', '<mass value="-10.0"/>'),
        "",
        "link 'trolley': <mass value> must be >= 0 and <= 1e+07 kg, got -10.0",
    ),
    "child link missing": (
        CRANE.replace('<child link="load"/>', '<child link="lode"/>'),
        "",
        "joint 'l' names the child link 'lode', which is not in the file; did you mean 'load'?",
    ),
    "load link missing": (
        CRANE,
        'load_link = "hook"\n',
        "crane.load_link = 'hook': no link of that name",
    ),
    "massless load": (
        CRANE.replace('<mass value="100.0"/>', '<mass value="0"/>'),
        "",
        "the load link 'load' has no mass",
    ),
    "load not below": (
        CRANE.replace('<axis xyz="0 0 -1"/>', '<axis xyz="1 0 0"/>'),
        "",
        "the load link 'load' is not below its suspension point: the hoist 'l' moves it along "
        "[1.0, 0.0, 0.0]",
    ),
    "missing limit": (
        CRANE.replace('effort="1e5" velocity="2.0"', 'velocity="2.0"'),
        "",
        "joint 'phi' has no effort limit",
    ),
    "no limit element": (
        CRANE.replace('<limit lower="0.5" upper="9.8" effort="1e4" velocity="2.0"/>', "", 1),
        "",
        "joint 's' has no lower, upper, effort, velocity limit",
    ),
    "continuous slewing": (
        CRANE.replace('name="phi" type="revolute"', 'name="phi" type="continuous"'),
        "",
        "joint 'phi' is continuous; a crane moves on revolute and prismatic joints",
    ),
    "swing link with mass": (
        CRANE.replace(
            '<link name="rope_swing1"/>',
            '<link name="rope_swing1"><inertial><mass value="2"/>'
            '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>',
        ),
        "",
        "the links of the swing joint 'theta1' must be massless",
    ),
    "inputs missing": (without_transmissions(CRANE), "", "crane.inputs is missing and"),
    "input joint missing": (
        CRANE,
        '[crane.inputs]\nM_b = "phi"\nF = "ss"\nM_w = "l"\n',
        "crane.inputs.F = 'ss': no joint of that name",
    ),
    "input on a fixed joint": (
        GANTRY,
        'load_link = "hook"\n' + GANTRY_INPUTS.replace('"cart"', '"cab_mount"'),
        "crane.inputs.F_y = 'cab_mount': the joint is fixed",
    ),
    "input on a swing joint": (
        CRANE,
        '[crane.inputs]\nM_b = "phi"\nF = "theta1"\nM_w = "l"\n',
        "'theta1' is a swing joint of the rope",
    ),
    "carrier left undriven": (
        CRANE,
        '[crane.inputs]\nM_b = "phi"\nM_w = "l"\n',
        "joint 's' is driven by no input",
    ),
    "input named like a column": (
        CRANE,
        '[crane.inputs]\nM_b = "phi"\nx = "s"\nM_w = "l"\n',
        "the input column 'x' would clash with a trajectory.csv column",
    ),
    "bridge inertia of a gantry": (
        GANTRY,
        'load_link = "hook"\nbridge_inertia = 100.0\n' + GANTRY_INPUTS,
        "crane.bridge_inertia applies to a revolute first carrier joint; 'bridge'",
    ),
    "winch key without a winch": (
        GANTRY,
        'load_link = "hook"\nwinch_radius = 0.2\n[crane.inputs]\nF_x = "bridge"\n'
        'F_y = "cart"\nF_l = "hoist"\n',
        "crane.winch_radius = 0.2 applies to the crane's one winch",
    ),
}


@pytest.mark.filterwarnings("error::RuntimeWarning")  # the CLI would print it: a second line
@pytest.mark.parametrize(("urdf", "crane", "expected"), CASES.values(), ids=CASES.keys())
def test_a_broken_crane_is_one_line_naming_the_element(tmp_path, urdf, crane, expected) -> None:
    assert expected in scenario_error(tmp_path, urdf, crane)


def test_an_inertial_outside_a_link_is_not_the_urdfs(tmp_path) -> None:
    """Extension blocks (<gazebo>, <extension>) may hold an <inertial> of their own, which urdfdom
    and Pinocchio ignore: only a link's own is checked."""
    extension = (
        '<gazebo reference="bridge"><inertial><mass>1.0</mass></inertial></gazebo>\n'
        "<extension><inertial/></extension>\n</robot>"
    )
    path = tmp_path / "crane.urdf"
    path.write_text(CRANE.replace("</robot>", extension), encoding="utf-8")
    urdf = read_urdf(path)
    assert urdf.path == path and "<gazebo" in urdf.xml


def test_dev_null_and_a_folder_are_named_for_what_they_are(tmp_path) -> None:
    assert "crane.urdf: /dev/null is a character device, not a URDF file" in scenario_error(
        tmp_path, None, urdf_path="/dev/null"
    )
    (tmp_path / "folder.urdf").mkdir()
    assert "folder.urdf is a folder, not a URDF file" in scenario_error(
        tmp_path, None, urdf_path="folder.urdf"
    )
    assert "file not found" in scenario_error(tmp_path, None, urdf_path="nope.urdf")


def test_pinocchio_is_silenced_and_named(tmp_path, capfd) -> None:
    """Were urdfdom to reject a file the checks let through, its C++ stderr would not show."""
    checked = read_urdf(REPO / "models" / "crane.urdf")
    xml = (
        "<robot name='x'><link name='a'/><joint name='j' type='revolute'><parent link='a'/>"
        "<child link='b'/><limit lower='0' upper='1' effort='1' velocity='1'/></joint></robot>"
    )  # the child link is missing: urdfdom prints "Failed to build tree" to stderr
    broken = type(checked)(**{**checked.__dict__, "xml": xml})
    with pytest.raises(ScenarioError, match=r"crane\.urdf: Pinocchio cannot load .* child link"):
        pinocchio_model(broken)
    assert capfd.readouterr().err == ""


def test_the_cli_prints_one_line_for_a_malformed_urdf(tmp_path) -> None:
    (tmp_path / "bad.urdf").write_text(CRANE[: CRANE.index('<joint name="s"')])
    (tmp_path / "case.toml").write_text('[crane]\nurdf = "bad.urdf"\n')
    proc = subprocess.run(
        [sys.executable, "-m", "crane_sim", "validate", str(tmp_path / "case.toml")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert proc.returncode == 2
    assert "not well-formed XML" in one_error_line(proc.stderr)


def test_a_sweep_over_crane_urdf_checks_every_file_before_running(tmp_path) -> None:
    """The URDF is checked when the scenario is parsed, so a sweep case refuses it up front."""
    base = load_scenario("maneuver2_line")
    with pytest.raises(ScenarioError, match=r"crane\.urdf: /etc/passwd is not well-formed XML"):
        base.with_overrides(**{"crane.urdf": "/etc/passwd"})
    gantry = base.with_overrides(
        **{"crane.urdf": str(REPO / "models" / "gantry_crane.urdf"), "crane.load_link": "hook"}
    )
    assert gantry.crane.inputs is None and gantry.crane.load_link == "hook"


READ_SHIPPED = """
import sys
from crane_sim.model.urdf import read_urdf
checked = read_urdf(sys.argv[1])
print(len(checked.joints), checked.root, checked.path, "yourdfpy" in sys.modules)
"""


def test_a_checked_urdf_is_remembered_and_yourdfpy_not_imported_again(tmp_path) -> None:
    urdf = tmp_path / "crane.urdf"
    urdf.write_bytes(Path(DEFAULT_URDF).read_bytes())
    env = {**os.environ, "CRANE_SIM_CACHE": str(tmp_path / "cache")}

    def read(path: Path) -> list[str]:
        command = [sys.executable, "-c", READ_SHIPPED, str(path)]
        done = subprocess.run(command, capture_output=True, text=True, env=env, check=True)
        return done.stdout.split()

    assert read(urdf) == ["5", "tower", str(urdf), "True"]  # checked by yourdfpy, remembered
    copy = tmp_path / "same_text.urdf"
    copy.write_bytes(urdf.read_bytes())
    assert read(copy) == ["5", "tower", str(copy), "False"]  # the same text: not parsed again
    (entry,) = (tmp_path / "cache" / "urdf").glob("*.pickle")
    entry.write_bytes(entry.read_bytes()[:40])  # a damaged entry is checked again and replaced
    assert read(copy) == ["5", "tower", str(copy), "True"]
    assert read(copy)[-1] == "False"
