"""A packaged sweep spec is found by its name: `cdpr-drake sweep e4_kc_slack`
reads analysis/sweeps/e4_kc_slack.yaml; a path is read as a path."""

import shutil

import pytest

from analysis.sweep import load_spec, packaged_specs, spec_path
from cdpr_drake.cli import main
from cdpr_drake.common.errors import ConfigError


def test_a_packaged_spec_by_name():
    assert "e4_kc_slack" in packaged_specs()
    path = spec_path("e4_kc_slack")
    assert path.name == "e4_kc_slack.yaml" and path.parent.name == "sweeps"
    spec = load_spec("e4_kc_slack")
    assert spec.name == "e4_kc_slack" and spec.scenario == "E4"
    assert [axis.key for axis in spec.grid] == ["tca.k_c", "slack_m"]


def test_a_path_is_a_path(tmp_path):
    copy = tmp_path / "mine.yaml"
    shutil.copy(spec_path("e4_kc_slack"), copy)
    assert spec_path(str(copy)) == copy
    assert load_spec(copy).name == "e4_kc_slack"
    with pytest.raises(ConfigError, match="cannot read file"):
        load_spec(tmp_path / "e4_kc_slack.yaml")  # a .yaml path is never a name


def test_an_unknown_name_lists_the_packaged_ones(capsys):
    with pytest.raises(ConfigError, match=r"one of \['e4_kc_slack'"):
        spec_path("no_such_sweep")
    assert main(["sweep", "no_such_sweep"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "expected a sweep spec file or one of" in err[0]
