"""pkcal.simulate against `pkcal simulate --json`, and its errors."""

import json

import pytest

import pkcal


@pytest.mark.parametrize(
    "kwargs, flags",
    [
        ({}, []),
        ({"iterations": 3}, ["--iterations", "3"]),
        ({"noise_um": 5.0, "repeats": 4, "seed": 9}, ["--noise-um", "5", "--repeats", "4", "--seed", "9"]),
    ],
)
def test_simulate_equals_the_cli_json(kwargs, flags, cli):
    expected = json.loads(cli("simulate", "--json", *flags).stdout)
    assert pkcal.simulate(**kwargs) == expected


def test_a_scenario_file_or_text(cli, tmp_path):
    text = cli("scenario").stdout
    assert pkcal.builtin_scenario() == text
    text = text.replace('name = "paper-2015"', 'name = "mine"').replace("noise_um = 0.0", "noise_um = 1.5")
    path = tmp_path / "s.toml"
    path.write_text(text)
    expected = json.loads(cli("simulate", "--scenario", path, "--json").stdout)
    assert expected["scenario"] == "mine"
    assert pkcal.simulate(str(path)) == expected
    assert pkcal.simulate(text) == expected


def test_simulation_errors_carry_the_cli_messages(cli, tmp_path):
    text = cli("scenario").stdout
    outside = tmp_path / "outside.toml"
    outside.write_text(text.replace("to = [550.0, 300.0]", "to = [650.0, 300.0]"))
    assert outside.read_text() != text
    r = cli("simulate", "--scenario", outside, check=False)
    with pytest.raises(pkcal.SimulationError) as e:
        pkcal.simulate(str(outside))
    assert str(e.value) == r.stderr.strip().removeprefix("error: ")
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace("noise_um = 0.0", "noise_um = -1.0"))
    r = cli("simulate", "--scenario", bad, check=False)
    with pytest.raises(pkcal.FormatError) as e:
        pkcal.simulate(str(bad))
    assert str(e.value) == r.stderr.strip().removeprefix("error: ")
    with pytest.raises(ValueError, match="noise_um=-1: the noise must be a finite number ≥ 0"):
        pkcal.simulate(noise_um=-1.0)
    with pytest.raises(ValueError, match="repeats=0: at least one reading"):
        pkcal.simulate(repeats=0)
