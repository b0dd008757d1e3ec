"""One registry of names (shaketable.choices): every help text, the README's synopsis and the
errors list exactly what the code accepts."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from shaketable import choices

ROOT = Path(__file__).resolve().parents[2]


def _squash(text: str) -> str:
    """Help text with click's line wrapping undone (it also breaks after a hyphen)."""
    return re.sub(r"\s+", " ", re.sub(r"(?<=\w-)\n\s*", "", text))


def test_the_code_accepts_exactly_the_registry():
    from shaketable.controllers.factory import CONTROLLERS as FACTORY
    from shaketable.estimators.dispatch import FAMILY_OF
    from shaketable.sim import runner

    assert tuple(FACTORY) == runner.CONTROLLERS == tuple(choices.CONTROLLERS)
    assert set(FAMILY_OF) == set(runner.ESTIMATORS) == set(choices.ESTIMATORS)
    assert "tvc" in choices.CONTROLLERS


@pytest.mark.parametrize(("command", "table"), [
    (("run",), choices.CONTROLLERS), (("rig", "run"), choices.CONTROLLERS),
    (("identify",), choices.CONTROLLERS), (("iterate",), choices.CONTROLLERS),
    (("dashboard",), choices.CONTROLLERS),
])
def test_every_controller_option_lists_every_controller(command, table, cli_in_process):
    p = cli_in_process(*command, "--help")
    assert p.returncode == 0
    help_text = _squash(p.stdout)
    controller_help = help_text.split("--controller", 1)[1].split(" --", 1)[0]
    for name, line in table.items():
        assert f"{name}: {_squash(line)}" in controller_help, (command, name)


@pytest.mark.parametrize("command", [("run",), ("rig", "run"), ("identify",), ("iterate",)])
def test_every_estimator_option_lists_every_estimator(command, cli_in_process):
    help_text = _squash(cli_in_process(*command, "--help").stdout)
    estimator_help = help_text.split("--estimator", 1)[1].split(" --", 1)[0]
    for name in choices.ESTIMATORS:
        assert f"{name}: " in estimator_help, (command, name)


@pytest.mark.parametrize("command", [("run",), ("rig", "run")])
def test_every_load_feedback_option_lists_every_choice(command, cli_in_process):
    help_text = _squash(cli_in_process(*command, "--help").stdout)
    lf_help = help_text.split("--load-feedback", 1)[1].split(" --", 1)[0]
    for name, line in choices.LOAD_FEEDBACK.items():
        assert f"{name}: {_squash(line)}" in lf_help, (command, name)


@pytest.mark.parametrize("command", [("identify",), ("iterate",)])
def test_lab_twin_option_lists_the_twins(command, cli_in_process):
    help_text = _squash(cli_in_process(*command, "--help").stdout)
    twin_help = help_text.split("--twin", 1)[1].split(" --", 1)[0]
    assert "passed to the runner" not in twin_help
    assert all(f"{name}: " in twin_help for name in choices.TWINS)
    # no Typer default (None: the rig's table, with --rig): the help says which twin it is
    assert "(default realistic;" in twin_help


def test_readme_synopsis_is_the_registry():
    readme = (ROOT / "README.md").read_text()
    synopsis = readme.split("shaketable run [--motion", 1)[1].split("```", 1)[0]
    for option, table in (("controller", choices.CONTROLLERS),
                          ("estimator", choices.ESTIMATORS),
                          ("camera", choices.CAMERAS), ("twin", choices.TWINS),
                          ("load-feedback", choices.LOAD_FEEDBACK)):
        written = re.search(rf"\[--{option} ([a-z|-]+)\]", synopsis).group(1)
        assert written == choices.synopsis(table), option
    # the list of controllers under the synopsis names each one
    for name in choices.CONTROLLERS:
        assert f"`{name}`" in readme.split("- `--controller`:", 1)[1].split("\n- ", 1)[0]


@pytest.mark.parametrize(("args", "option"), [
    (("run", "--controller", "lqr"), "--controller"),
    (("run", "--estimator", "pf"), "--estimator"),
    (("identify", "--controller", "lqr"), "--controller"),
    (("iterate", "--twin", "rubber"), "--twin"),
    (("compare", "--twin", "rubber"), "--twin"),
])
def test_unknown_names_are_one_line_listing_the_registry(args, option, cli_in_process):
    p = cli_in_process(*args)
    assert p.returncode == 2
    line = p.stderr.strip()
    assert line.startswith(f"error: {option} {args[-1]!r} is unknown") and "\n" not in line
    table = {"--controller": choices.CONTROLLERS, "--estimator": choices.ESTIMATORS,
             "--twin": choices.TWINS}[option]
    assert ", ".join(table) in line


def test_the_dashboard_accepts_what_it_lists():
    from shaketable.dashboard.live import LiveOptions

    assert LiveOptions.from_json({"controller": "tvc"}).controller == "tvc"
    with pytest.raises(ValueError, match="tvc"):
        LiveOptions.from_json({"controller": "lqr"})
