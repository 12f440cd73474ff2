"""Tests for common/scenario/schema.py and common/scenario/validate.py: the shipped scenarios,
round trips, ``--set`` overrides, docs/scenarios.md against the dataclasses, and one error per bad
input (through the real CLI for the cases a user meets first, through ``load`` for the rest)."""

import dataclasses
import math
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from covtrack.common.control import trajectories as tj
from covtrack.common.control.tracking import METHODS
from covtrack.common.protocol.channel import DELIVERIES
from covtrack.common.protocol.faults import FAULT_FIELDS
from covtrack.common.scenario.schema import (
    TABLES,
    TARGET_TABLES,
    ScenarioError,
    dumps,
    from_dict,
    link_radius,
    load,
    to_dict,
)
from tests.support.doctables import doc_tables

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
DOC = ROOT / "docs" / "scenarios.md"
BASE = SCENARIOS / "base.toml"
REQUIRED = ("base", "importance", "fixed_targets", "expansion", "triangle", "separating",
            "crossing", "experiment")  # docs/scenarios.md, "The scenarios in `scenarios/`"
ALL = sorted(SCENARIOS.glob("*.toml"))


def _ids(paths):
    return [p.stem for p in paths]


def _targets_over_run(sc):
    f, m = sc.targets.formation, sc.targets.motion
    return [tj.positions(f, m, k) for k in range(sc.run.steps)]


def _inside(p, area):
    x0, x1, y0, y1 = area
    return x0 <= p[0] <= x1 and y0 <= p[1] <= y1


# ------------------------------------------------------------------ the shipped scenarios


def test_every_required_scenario_exists():
    assert {p.stem for p in ALL} >= set(REQUIRED)


@pytest.mark.parametrize("path", ALL, ids=_ids(ALL))
def test_scenario_loads_and_round_trips(path):
    sc = load(path)
    assert sc.source == str(path)
    assert sc.run.name == path.stem  # run directories are named after the file
    assert sc.n_agents >= 1
    assert from_dict(to_dict(sc), sc.source) == sc
    text = dumps(sc)
    assert from_dict(tomllib.loads(text), sc.source) == sc
    assert dumps(from_dict(tomllib.loads(text), sc.source)) == text  # a fixed point


@pytest.mark.parametrize("path", ALL, ids=_ids(ALL))
def test_scenario_comments_record_the_choices(path):
    head = [ln for ln in path.read_text().splitlines() if ln.startswith("#")]
    assert len(head) >= 3, "say what the paper gives and what we chose"
    assert "chose" in " ".join(head)


def _raw_method(path):  # no validation here: a broken file fails its own test, not collection
    return tomllib.loads(path.read_text()).get("tracking", {}).get("method", "boundaries")


FIXED_AREA = [p for p in ALL if _raw_method(p) in ("importance", "static")]


@pytest.mark.parametrize("path", FIXED_AREA, ids=_ids(FIXED_AREA))
def test_fixed_area_holds_agents_and_the_whole_motion(path):
    sc = load(path)
    area = sc.tracking.area
    assert all(_inside(p, area) for p in sc.agents.positions)
    if sc.targets is not None:
        for k, pts in enumerate(_targets_over_run(sc)):
            assert all(_inside(p, area) for p in pts), f"step {k}: a target left the area"


def test_base_is_the_papers_base_experiment():
    sc = load(BASE)
    assert (sc.n_agents, sc.n_targets, sc.run.steps) == (6, 12, 60)
    assert (sc.agents.sensing_radius_m, sc.agents.comm_radius_m) == (3.0, 6.0)
    assert sc.tracking.method == "boundaries"
    f, m = sc.targets.formation, sc.targets.motion
    assert (f.kind, f.rows, f.cols, m.kind, m.velocity_m_per_step) == ("grid", 3, 4, "linear",
                                                                        (0.3, 0.0))


def test_importance_is_base_with_importance_functions():
    base, imp = load(BASE), load(SCENARIOS / "importance.toml")
    assert imp.tracking.method == "importance" and imp.tracking.area is not None
    assert imp.agents == base.agents and imp.targets == base.targets
    assert imp.run.steps == base.run.steps == 60


def test_fixed_targets_has_three_static_points_and_runs_with_both_methods():
    sc = load(SCENARIOS / "fixed_targets.toml")
    assert sc.targets.formation.kind == "points" and sc.n_targets == 3
    assert sc.targets.motion.kind == "static"
    other = "boundaries" if sc.tracking.method == "importance" else "importance"
    assert load(SCENARIOS / "fixed_targets.toml", [f"tracking.method={other}"]).tracking.method \
        == other


def test_expansion_is_plain_coverage_from_a_corner():
    sc = load(SCENARIOS / "expansion.toml")
    assert sc.tracking.method == "static" and sc.targets is None
    x0, x1, y0, y1 = sc.tracking.area
    xs = [p[0] for p in sc.agents.positions]
    ys = [p[1] for p in sc.agents.positions]
    assert max(xs) - x0 < 0.25 * (x1 - x0) and max(ys) - y0 < 0.25 * (y1 - y0)


def test_triangle_is_five_agents_ten_moving_targets():
    sc = load(SCENARIOS / "triangle.toml")
    f, m = sc.targets.formation, sc.targets.motion
    assert (sc.n_agents, sc.n_targets, f.kind, f.rows) == (5, 10, "triangle", 4)
    assert sc.tracking.method == "boundaries" and m.kind != "static"
    assert tj.positions(f, m, 10) != tj.positions(f, m, 0)


def test_separating_targets_separate_and_crossing_targets_cross():
    sep = load(SCENARIOS / "separating.toml")
    assert sep.tracking.method == "importance" and sep.targets.motion.kind == "separating"
    gaps = [math.dist(*pts) for pts in _targets_over_run(sep)]
    assert all(b > a for a, b in zip(gaps, gaps[1:], strict=False))
    cro = load(SCENARIOS / "crossing.toml")
    assert cro.tracking.method == "importance" and cro.targets.motion.kind == "crossing"
    dy = [p[0][1] - p[1][1] for p in _targets_over_run(cro)]
    assert dy[0] * dy[-1] < 0  # target 0 starts below target 1 and ends above it


def test_experiment_matches_the_real_experiment():
    sc = load(SCENARIOS / "experiment.toml")
    a, f, m = sc.agents, sc.targets.formation, sc.targets.motion
    assert (sc.n_agents, sc.n_targets, f.rows, f.cols) == (6, 12, 3, 4)
    assert (a.sensing_radius_m, a.safety_radius_m, a.goal_tolerance_m) == (0.5, 0.075, 0.065)
    assert a.kinematics == "unicycle" and sc.tracking.method == "boundaries"
    assert a.comm_radius_m >= 2 * a.sensing_radius_m  # s is not reduced
    assert (m.kind, m.speed_m_per_step) == ("u_turn", 0.035)
    radii = {round(abs(y - m.turn_center_y_m), 9) for _, y in tj.initial_positions(f)}
    assert radii == {0.15, 0.45, 0.75}
    # goals within link_radius of the midpoints, reached within the tolerance: links stay <= r
    assert 2 * (link_radius(sc) + a.goal_tolerance_m) <= a.comm_radius_m + 1e-12


# ------------------------------------------------------------------ --set overrides


def test_override_number_string_list_and_nested_key():
    sc = load(BASE, [
        "run.steps=80",
        "agents.sensing_radius_m=2.5",
        'run.name="other"',
        "tracking.method=importance",  # a bare word is a string
        "tracking.area=[-12.0, 24.0, -8.0, 8.0]",
        "agents.positions=[[0.0, 0.0], [1.0, 0.0]]",
        "targets.motion.velocity_m_per_step=[0.25, 0.0]",
        "targets.formation.spacing_m=1.5",
    ])
    assert (sc.run.steps, sc.run.name, sc.agents.sensing_radius_m) == (80, "other", 2.5)
    assert sc.tracking.method == "importance" and sc.tracking.area == (-12.0, 24.0, -8.0, 8.0)
    assert sc.agents.positions == ((0.0, 0.0), (1.0, 0.0)) and sc.agents.count == 2
    assert sc.targets.motion.velocity_m_per_step == (0.25, 0.0)
    assert sc.targets.formation.spacing_m == 1.5
    assert load(BASE).run.steps == 60  # the file is untouched


def test_override_creates_missing_tables():
    sc = load(SCENARIOS / "expansion.toml",
              ["targets.formation.kind=points", "targets.formation.points=[[5.0, 5.0]]",
               "targets.motion.kind=static"])
    assert sc.n_targets == 1 and sc.targets.formation.points == ((5.0, 5.0),)


@pytest.mark.parametrize("item, says", [
    ("run.steps", "expected key.path=value"),
    ("=3", "expected key.path=value"),
    ("agents..count=3", "expected key.path=value"),
    ("run.steps.x=1", "run.steps is not a table"),
    ("run.stepz=1", "run.stepz: unknown key"),
    ("run.steps=ten", "run.steps: expected an integer, got 'ten'"),
    ("run.steps=2.5", "run.steps: expected an integer, got 2.5"),
    ("agents.sensing_radius_m=-1", "agents.sensing_radius_m: must be > 0, got -1.0"),
    ("tracking.method=magic", "tracking.method: must be one of"),
])
def test_bad_override_is_a_scenario_error(item, says):
    with pytest.raises(ScenarioError, match=re.escape(says)) as exc:
        load(BASE, [item])
    assert str(exc.value).startswith(f"{BASE}: ")


# ------------------------------------------------------------------ docs/scenarios.md

DOC_TABLES = {**TABLES, **{f"targets.{n}": c for n, c in TARGET_TABLES.items()}}
ENUMS = {("agents", "kinematics"): ("integrator", "unicycle"),
         ("tracking", "method"): METHODS,
         ("faults", "policy"): ("respawn", "drop"),
         ("faults", "delivery"): DELIVERIES,
         ("ros2", "range"): ("localhost", "subnet"),
         ("targets.formation", "kind"): tj.FORMATION_KINDS,
         ("targets.motion", "kind"): tj.MOTION_KINDS}


def _doc_tables() -> dict[str, dict[str, list[str]]]:
    """{table: {key: [default, unit, allowed, meaning]}} from the '### `[table]`' sections."""
    return doc_tables(DOC, r"###\s+`\[([a-z0-9_.]+)\]`\s*")


def _doc_default(cell: str):
    if cell == "required":
        return dataclasses.MISSING
    if cell == "not set":
        return None
    literal = re.fullmatch(r"`(.*)`", cell)
    assert literal, f"default {cell!r}: a TOML value in backticks, 'required' or 'not set'"
    return tomllib.loads(f"v = {literal.group(1)}")["v"]


def _field_default(f):
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return dataclasses.MISSING


def _as_lists(v):
    return [_as_lists(x) for x in v] if isinstance(v, tuple | list) else v


def test_doc_documents_exactly_the_tables():
    assert set(_doc_tables()) == set(DOC_TABLES)


@pytest.mark.parametrize("table", list(DOC_TABLES))
def test_doc_keys_equal_dataclass_fields_both_ways(table):
    documented = set(_doc_tables()[table])
    fields = {f.name for f in dataclasses.fields(DOC_TABLES[table])}
    assert documented - fields == set(), "documented but not in the dataclass"
    assert fields - documented == set(), "in the dataclass but not documented"


@pytest.mark.parametrize("table", list(DOC_TABLES))
def test_doc_defaults_equal_dataclass_defaults(table):
    rows = _doc_tables()[table]
    for f in dataclasses.fields(DOC_TABLES[table]):
        default, unit, allowed, meaning = rows[f.name]
        assert unit and allowed and meaning, f"{table}.{f.name}: fill every column"
        assert _doc_default(default) == _as_lists(_field_default(f)), f"{table}.{f.name}"


@pytest.mark.parametrize("where, words", list(ENUMS.items()), ids=[".".join(k) for k in ENUMS])
def test_doc_allowed_words_equal_the_code(where, words):
    allowed = _doc_tables()[where[0]][where[1]][2]
    assert re.findall(r'`"([a-z_-]+)"`', allowed) == list(words)


def test_doc_units_and_ranges_of_the_fault_fields_equal_the_fault_fields():
    rows = _doc_tables()["faults"]
    assert [f.range_text() for f in FAULT_FIELDS] == [
        "[0, 0.95]", "[0, 10000] ms", "[0, 10000] ms", "[0, 1]", "[0, 1]"]
    for f in FAULT_FIELDS:
        _default, unit, allowed, _meaning = rows[f.name]
        assert (unit, allowed) == (f.unit or "—", f"[0, {f.high:g}]"), f.name


# ------------------------------------------------------------------ bad input through the CLI

BASE_TEXT = """\
[run]
name = "bad"
steps = 2

[agents]
positions = [[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]]
sensing_radius_m = 3.0
comm_radius_m = 6.0
"""


def _cli(tmp_path, text=None, *, path=None):
    """Run ``covtrack run`` on ``text`` (written to a file) or on ``path``; (rc, stderr, path)."""
    if path is None:
        path = tmp_path / "s.toml"
        path.write_text(text)
    cmd = [sys.executable, "-m", "covtrack", "run", str(path), "--centralized",
           "--out", str(tmp_path / "runs"), "--rerun", "off", "--no-progress"]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    return proc.returncode, proc.stderr, str(path)


def _assert_one_line_error(rc, err, *parts):
    assert rc == 2, err
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("covtrack: error: ")
    for part in parts:
        assert part in lines[0], f"{part!r} not in {lines[0]!r}"


def _edit(old, new):
    assert old in BASE_TEXT
    return BASE_TEXT.replace(old, new)


def test_cli_unknown_key(tmp_path):
    rc, err, path = _cli(tmp_path, _edit("sensing_radius_m", "sensign_radius_m"))
    _assert_one_line_error(rc, err, path, "agents.sensign_radius_m", "unknown key", "3.0")


def test_cli_wrong_type(tmp_path):
    rc, err, path = _cli(tmp_path, _edit("steps = 2", 'steps = "ten"'))
    _assert_one_line_error(rc, err, path, "run.steps", "expected an integer", "'ten'")


def test_cli_negative_radius(tmp_path):
    rc, err, path = _cli(tmp_path, _edit("sensing_radius_m = 3.0", "sensing_radius_m = -3.0"))
    _assert_one_line_error(rc, err, path, "agents.sensing_radius_m", "must be > 0", "-3.0")


def test_cli_zero_radius(tmp_path):
    rc, err, path = _cli(tmp_path, _edit("comm_radius_m = 6.0", "comm_radius_m = 0.0"))
    _assert_one_line_error(rc, err, path, "agents.comm_radius_m", "must be > 0", "0.0")


def test_cli_coincident_agents(tmp_path):
    rc, err, path = _cli(tmp_path, _edit("[4.0, 0.0]", "[2.0, 0.0]"))
    _assert_one_line_error(rc, err, path, "agents.positions[2]", "coincides with agent 1",
                           "[2.0, 0.0]")


def test_cli_nan(tmp_path):
    rc, err, path = _cli(tmp_path, _edit("comm_radius_m = 6.0", "comm_radius_m = nan"))
    _assert_one_line_error(rc, err, path, "agents.comm_radius_m", "finite", "nan")


def test_cli_fewer_than_one_agent(tmp_path):
    rc, err, path = _cli(tmp_path, _edit("[[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]]", "[]"))
    _assert_one_line_error(rc, err, path, "agents.positions", "at least 1 agent", "count = 0")


def test_cli_disconnected_initial_graph_names_the_components(tmp_path):
    text = _edit("[[0.0, 0.0], [2.0, 0.0], [4.0, 0.0]]",
                 "[[0.0, 0.0], [2.0, 0.0], [20.0, 0.0], [40.0, 0.0], [42.0, 0.0]]")
    rc, err, path = _cli(tmp_path, text)
    _assert_one_line_error(rc, err, path, "agents.positions", "disconnected", "r = 6.0 m",
                           "3 components", "{0, 1}", "{2}", "{3, 4}")


def test_cli_missing_file(tmp_path):
    rc, err, path = _cli(tmp_path, path=tmp_path / "nowhere.toml")
    _assert_one_line_error(rc, err, path, "file not found")


def test_cli_toml_syntax_error(tmp_path):
    rc, err, path = _cli(tmp_path, _edit("steps = 2", "steps = = 2"))
    _assert_one_line_error(rc, err, path, "not valid TOML", "line 3")


def test_cli_good_run_records_a_scenario_that_reloads(tmp_path):
    rc, err, path = _cli(tmp_path, BASE_TEXT)
    assert rc == 0, err
    (run,) = (tmp_path / "runs").iterdir()
    assert load(run / "scenario.toml") == from_dict(to_dict(load(path)), str(run / "scenario.toml"))


# ------------------------------------------------------------------ more errors, through load()


def _load(tmp_path, text, overrides=()):
    path = tmp_path / "s.toml"
    path.write_text(text)
    return load(path, list(overrides)), str(path)


def _raises(tmp_path, text, says, overrides=()):
    path = tmp_path / "s.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as exc:
        load(path, list(overrides))
    msg = str(exc.value)
    assert msg.startswith(f"{path}: ") and "\n" not in msg
    for part in ([says] if isinstance(says, str) else says):
        assert part in msg, f"{part!r} not in {msg!r}"
    return msg


TARGETS = """
[targets.formation]
kind = "grid"
rows = 1
cols = 2
spacing_m = 1.0
center = [2.0, 5.0]

[targets.motion]
kind = "linear"
"""


@pytest.mark.parametrize("method", ["static", "importance"])
def test_agent_outside_the_area(tmp_path, method):
    area = "[-1.0, 3.0, -1.0, 3.0]"
    text = BASE_TEXT + TARGETS + f'\n[tracking]\nmethod = "{method}"\narea = {area}\n'
    _raises(tmp_path, text, ["agents.positions[2]", "[4.0, 0.0]", "outside tracking.area", area])


def test_agent_on_the_area_edge_is_inside(tmp_path):
    text = BASE_TEXT + '\n[tracking]\nmethod = "static"\narea = [0.0, 4.0, 0.0, 3.0]\n'
    sc, _ = _load(tmp_path, text)
    assert sc.tracking.area == (0.0, 4.0, 0.0, 3.0)


@pytest.mark.parametrize("method", ["static", "importance"])
def test_fixed_area_method_needs_an_area(tmp_path, method):
    _raises(tmp_path, BASE_TEXT + TARGETS + f'\n[tracking]\nmethod = "{method}"\n',
            ["tracking.area", "required", method])


def test_bad_area_is_caught_even_with_boundaries(tmp_path):
    _raises(tmp_path, BASE_TEXT + "\n[tracking]\narea = [5.0, 1.0, 0.0, 1.0]\n",
            ["tracking.area", "xmin < xmax", "[5.0, 1.0, 0.0, 1.0]"])


def test_importance_needs_targets(tmp_path):
    _raises(tmp_path, BASE_TEXT + '\n[tracking]\nmethod = "importance"\narea = [-1, 5, -1, 1]\n',
            ["targets", "needs targets"])


def test_link_radius_above_half_r(tmp_path):
    _raises(tmp_path, BASE_TEXT, ["agents.link_radius_m", "<= comm_radius_m / 2 = 3.0", "3.5"],
            ["agents.link_radius_m=3.5"])


def test_link_radius_half_r_is_allowed(tmp_path):
    sc, _ = _load(tmp_path, BASE_TEXT, ["agents.link_radius_m=3.0"])
    assert link_radius(sc) == 3.0


@pytest.mark.parametrize("item, says", [
    ("tracking.method=magic", ["tracking.method", "'magic'", "boundaries"]),
    ("agents.kinematics=bicycle", ["agents.kinematics", "'bicycle'"]),
    ("agents.safety_radius_m=-0.1", ["agents.safety_radius_m", ">= 0", "-0.1"]),
    ("agents.goal_tolerance_m=0", ["agents.goal_tolerance_m", "> 0", "0.0"]),
    ("agents.layout_origin=[1.0]", ["agents.layout_origin", "expected 2 values", "[1.0]"]),
    ("agents.positions=[[0.0, 0.0], [1.0, inf]]", ["agents.positions[1][1]", "finite", "inf"]),
    ("agents.count=5", ["agents.count", "5", "3 positions"]),
    ("agents.sensing_radius_m=true", ["agents.sensing_radius_m", "a number", "True"]),
    ("tracking.density_sigma2=0", ["tracking.density_sigma2", "> 0", "0.0"]),
    ("run.steps=0", ["run.steps", ">= 1", "0"]),
    ("run.seed=-1", ["run.seed", ">= 0", "-1"]),
    ('run.name="a b"', ["run.name", "'a b'"]),
    ("zzz=1", ["zzz: unknown key (value 1)", "keys are run, agents, tracking, faults, targets"]),
    ("agents=3", ["agents", "expected a table", "3"]),
])
def test_bad_values(tmp_path, item, says):
    _raises(tmp_path, BASE_TEXT, says, [item])


@pytest.mark.parametrize("fld", FAULT_FIELDS, ids=[f.name for f in FAULT_FIELDS])
def test_fault_ranges_are_those_of_the_fault_fields(tmp_path, fld):
    sc, _ = _load(tmp_path, BASE_TEXT, [f"faults.{fld.name}={fld.high}"])
    assert getattr(sc.faults, fld.name) == fld.high
    over = fld.high * 1.5
    _raises(tmp_path, BASE_TEXT, [f"faults.{fld.name}: must be in {fld.range_text()}",
                                  f"got {over}"], [f"faults.{fld.name}={over}"])
    node = f'faults.nodes=[{{node = "agent:1", {fld.name} = -1.0}}]'
    _raises(tmp_path, BASE_TEXT, [f"faults.nodes[0].{fld.name}: must be in", "got -1.0"], [node])
    link = f'faults.links=[{{src = "agent:1", dst = "agent:2", {fld.name} = "x"}}]'
    _raises(tmp_path, BASE_TEXT, f"faults.links[0].{fld.name}: expected a number, got 'x'", [link])


def test_ints_are_accepted_where_numbers_are_expected(tmp_path):
    sc, _ = _load(tmp_path, BASE_TEXT, ["agents.sensing_radius_m=2", "agents.positions=[[0, 0]]"])
    assert sc.agents.sensing_radius_m == 2.0 and isinstance(sc.agents.sensing_radius_m, float)
    assert sc.agents.positions == ((0.0, 0.0),)


def test_count_builds_the_grid_layout(tmp_path):
    text = ("[agents]\ncount = 5\nlayout_spacing_m = 1.5\nlayout_origin = [1.0, 2.0]\n")
    sc, _ = _load(tmp_path, text)
    assert sc.agents.positions == ((1.0, 2.0), (2.5, 2.0), (4.0, 2.0), (1.0, 3.5), (2.5, 3.5))
    assert sc.agents.count == 5


@pytest.mark.parametrize("table, says", [
    ("[targets.formation]\nkind = \"grid\"\nrows = 0\n[targets.motion]\nkind = \"static\"\n",
     ["targets.formation.rows: must be an integer >= 1", "got 0"]),
    ("[targets.formation]\nkind = \"hexagon\"\n[targets.motion]\nkind = \"static\"\n",
     ["targets.formation.kind: must be one of", "'hexagon'"]),
    ("[targets.formation]\nkind = \"grid\"\npoints = [[0.0, 0.0]]\n[targets.motion]\n"
     "kind = \"static\"\n", ["targets.formation.points: must be empty unless kind is 'points'"]),
    ("[targets.formation]\nkind = \"grid\"\n[targets.motion]\nkind = \"warp\"\n",
     ["targets.motion.kind: must be one of", "'warp'"]),
    ("[targets.formation]\nkind = \"grid\"\n[targets.motion]\nkind = \"u_turn\"\n"
     "turn_x_m = 0.0\n", ["targets.motion.turn_x_m: must be >= every target's start x", "0.0"]),
    ("[targets.formation]\nkind = \"grid\"\nrows = 1\ncenter = [0.0, 1.0]\n[targets.motion]\n"
     "kind = \"u_turn\"\nturn_x_m = 5.0\nturn_center_y_m = 1.0\n",
     ["targets.motion.turn_center_y_m: must differ from every start y", "1.0"]),
    ("[targets.formation]\nkind = \"grid\"\n[targets.motion]\nkind = \"separating\"\n",
     ["targets.formation: must have exactly 2 targets", "'separating'", "got 12"]),
    ("[targets.formation]\nkind = \"grid\"\nrows = 1\ncols = 2\n[targets.motion]\n"
     "kind = \"crossing\"\namplitude_m = 0.0\n", ["targets.motion.amplitude_m: must be > 0"]),
    ("[targets.formation]\nkind = \"grid\"\n[targets.motion]\nkind = \"linear\"\n"
     "speed_m_per_step = 0.0\nstop_after_steps = -1\n",
     ["targets.motion.stop_after_steps: must be an integer >= 0", "-1"]),
    ("[targets.formation]\nkind = \"grid\"\n[targets.motion]\nkind = \"waypoints\"\n"
     "waypoints = [[0.0, 0.0]]\n", ["targets.motion.waypoints: must have >= 2 points"]),
    ("[targets.formation]\nrows = 2\n[targets.motion]\nkind = \"static\"\n",
     ["targets.formation.kind: required key is missing", "grid, triangle, points"]),
    ("[targets.formation]\nkind = \"grid\"\n",
     ["targets.motion.kind: required key is missing", "static"]),
    ("[targets]\nspeed = 1\n", ["targets.speed: unknown key", "1"]),
    ("[targets.formation]\nkind = \"grid\"\nsize = 3\n", ["targets.formation.size: unknown key"]),
])
def test_bad_targets_carry_the_targets_prefix(tmp_path, table, says):
    _raises(tmp_path, BASE_TEXT + "\n" + table, says)


def test_unreadable_files(tmp_path):
    (tmp_path / "dir.toml").mkdir()
    with pytest.raises(ScenarioError, match="dir.toml: cannot read the file"):
        load(tmp_path / "dir.toml")
    (tmp_path / "bin.toml").write_bytes(b"\xff\xfe\x00")
    with pytest.raises(ScenarioError, match=r"bin.toml: not UTF-8 text \(byte 0\)"):
        load(tmp_path / "bin.toml")
