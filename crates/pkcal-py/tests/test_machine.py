"""Machines: construction, files, parameters, and the errors of each, with the CLI's messages."""

import numpy as np
import pytest

import pkcal
from conftest import PAPER_ERRORS, random_machine


def cli_kinds(cli):
    """`pkcal kinds`: name → (aliases, command axes, pose axes, parameter names)."""
    kinds, name = {}, None
    for line in cli("kinds").stdout.splitlines():
        if not line.startswith(" "):
            name, rest = line.split(" (also: ", 1)
            kinds[name] = {"aliases": rest.split(")")[0].split(", ")}
        else:
            key, _, values = line.strip().partition(": ")
            names = [v.split(" (")[0] for v in values.split(", ")]
            kinds[name][key.split(" (")[0]] = names
    return kinds


def test_kinds_are_the_cli_registry(cli):
    by_cli = cli_kinds(cli)
    assert pkcal.kinds() == list(by_cli)
    for name, k in by_cli.items():
        for alias in [name] + k["aliases"]:
            m = pkcal.Machine(alias)
            assert m.kind == name and m == pkcal.Machine(name)
            assert m.command_axes == k["commands"] and m.pose_axes == k["pose"]
            assert m.param_names == k["error parameters"]


def test_kinds_and_aliases(cli):
    known = ", ".join(pkcal.kinds())
    a, b = pkcal.Machine("scissor-2015"), pkcal.Machine("scissor")
    assert a == b and a.kind == "scissor-2015"
    assert a.command_axes == ["d1", "d2"] and a.pose_axes == ["x", "y"]
    assert a.param_names == ["h1", "h2", "e1", "e2", "s1", "s2", "gamma", "dl_ac", "dl_cp", "dl_bc",
                             "dl_cq", "dl_pe", "dl_qe"]
    with pytest.raises(ValueError, match=f'unknown mechanism kind "octopod"; the known kinds are {known}'):
        pkcal.Machine("octopod")


def test_the_default_machine_is_the_cli_default(cli):
    # `pkcal machine` prints the paper's real machine; its geometry is the default one.
    real = pkcal.Machine.from_toml(cli("machine").stdout)
    assert real.nominal() == pkcal.Machine("scissor")
    assert real.params == {n: PAPER_ERRORS.get(n, 0.0) for n in real.param_names}
    assert real == pkcal.Machine("scissor", errors=PAPER_ERRORS)
    assert real.to_toml() == cli("machine").stdout


def test_keywords_build_the_machine_its_file_describes(tmp_path):
    m = pkcal.Machine("scissor", link_length=250.0, stroke=[-10.0, 700.0], min_gap=30.0, min_link_angle_deg=7.5,
                      errors={"h1": 0.01, "gamma": 1e-4})
    g = m.geometry
    # The angle is kept in radians inside: degrees come back to within one rounding.
    assert g.pop("min_link_angle_deg") == pytest.approx(7.5, rel=1e-15)
    assert g == {"link_length": 250.0, "stroke": [-10.0, 700.0], "min_gap": 30.0}
    path = tmp_path / "m.toml"
    path.write_text(m.to_toml())
    assert pkcal.Machine.from_toml(str(path)) == m
    assert pkcal.Machine.from_toml(path) == m
    assert pkcal.Machine.from_toml(m.to_toml()) == m


def test_random_machines_round_trip_through_toml_exactly():
    # The file is a fixed point: machine → file → machine → file gives the same text, and
    # a machine read from a file is read back equal. (A machine built from keywords may
    # differ from its file's by one rounding of θ_min: the file holds degrees, the machine
    # radians.)
    rng = np.random.default_rng(3)
    for _ in range(200):
        m = random_machine(rng)
        back = pkcal.Machine.from_toml(m.to_toml())
        assert back.to_toml() == m.to_toml() and back.params == m.params
        assert pkcal.Machine.from_toml(back.to_toml()) == back


def test_with_params_returns_a_new_machine():
    m = pkcal.Machine("scissor")
    a = m.with_params({"e1": 3.0})
    b = m.with_params(e1=3.0)
    values = [0.0] * 13
    values[2] = 3.0
    c = m.with_params(values)
    assert a == b == c and a.params["e1"] == 3.0 and m.params["e1"] == 0.0
    assert a.nominal() == m
    with pytest.raises(ValueError, match="unknown parameter `e9`; the parameters are h1, h2"):
        m.with_params(e9=1.0)
    with pytest.raises(ValueError, match="3 values given, the scissor-2015 mechanism has 13"):
        m.with_params([1.0, 2.0, 3.0])
    with pytest.raises(pkcal.InvalidModelError, match="`dl_ac` = -300: makes the link length l \\+ dl_ac non-positive"):
        m.with_params(dl_ac=-300.0)
    with pytest.raises(pkcal.InvalidModelError, match="`s1` = -1: must exceed -1"):
        m.with_params(s1=-1.0)
    with pytest.raises(pkcal.InvalidModelError, match="`h1` = NaN: must be a finite number"):
        m.with_params(h1=float("nan"))


@pytest.mark.parametrize(
    "kwargs, text",
    [
        ({"link_length": -1.0}, "`geometry.link_length` = -1: must be positive (mm)"),
        ({"stroke": [600.0, 0.0]}, "`geometry.stroke` = 0: the stroke [600, 0] is empty"),
        ({"min_gap": 500.0}, "`geometry.min_gap` = 500: must be smaller than 2 l = 400 mm"),
        ({"min_link_angle_deg": 95.0}, "`geometry.min_link_angle_deg` = 95: must lie in (0°, 90°)"),
        ({"link_length": float("inf")}, "`geometry.link_length` = inf: must be a finite number"),
        ({"errors": {"dl_pe": -250.0}}, "`errors.dl_pe` = -250: must be within ±20 mm (10 % of the link length 200 mm)"),
        ({"errors": {"zz": 1.0}}, "`errors.zz` = 1: unknown error parameter; the known ones are h1"),
    ],
)
def test_unphysical_keywords_raise_invalid_model(kwargs, text):
    with pytest.raises(pkcal.InvalidModelError) as e:
        pkcal.Machine("scissor", **kwargs)
    assert str(e.value).startswith('pkcal.Machine("scissor-2015", ...): ')
    assert text in str(e.value)


def test_wrong_keyword_types():
    with pytest.raises(ValueError, match="unknown geometry key `length`"):
        pkcal.Machine("scissor", length=200.0)
    with pytest.raises(TypeError, match="geometry key `link_length`: expected a number"):
        pkcal.Machine("scissor", link_length="long")
    with pytest.raises(TypeError, match='errors\\["h1"\\]: expected a number'):
        pkcal.Machine("scissor", errors={"h1": "x"})


@pytest.mark.parametrize(
    "text",
    [
        "[geometry]\nlink_length = 'a'\nstroke = [0.0, 600.0]\nmin_gap = 40.0\nmin_link_angle_deg = 5.0\n",
        "[geometry]\nlink_length = -200.0\nstroke = [0.0, 600.0]\nmin_gap = 40.0\nmin_link_angle_deg = 5.0\n",
        "[geometry]\nlink_length = 200.0\nstroke = [0.0, 600.0]\nmin_gap = 40.0\n",
        "[geometry]\nlink_length = 200.0\nstroke = [0.0, 600.0]\nmin_gap = 40.0\nmin_link_angle_deg = 5.0\n[errors]\nq1 = 2.0\n",
        "[geometry\n",
    ],
)
def test_bad_machine_files_raise_format_error_with_the_cli_message(text, cli, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    r = cli("fk", "100", "300", "--machine", path, check=False)
    assert r.returncode == 1
    with pytest.raises(pkcal.FormatError) as e:
        pkcal.Machine.from_toml(str(path))
    assert str(e.value) == r.stderr.strip().removeprefix("error: ")
    assert f"{path}:" in str(e.value)


def test_unreadable_files_raise_oserror(cli, tmp_path):
    missing = tmp_path / "missing.toml"
    r = cli("fk", "100", "300", "--machine", missing, check=False)
    with pytest.raises(OSError) as e:
        pkcal.Machine.from_toml(str(missing))
    assert str(e.value) == r.stderr.strip().removeprefix("error: ")
    with pytest.raises(TypeError):
        pkcal.Machine.from_toml(42)


def test_every_public_item_has_a_docstring_and_array_functions_state_units():
    missing = []
    for name in [n for n in dir(pkcal) if not n.startswith("_")]:
        obj = getattr(pkcal, name)
        if not getattr(obj, "__doc__", None):
            missing.append(name)
        if isinstance(obj, type) and not issubclass(obj, BaseException):
            missing += [f"{name}.{a}" for a in dir(obj) if not a.startswith("_") and not getattr(obj, a).__doc__]
    assert missing == []
    for f in [pkcal.Machine.forward, pkcal.Machine.inverse, pkcal.Machine.jacobian, pkcal.Machine.param_jacobian,
              pkcal.Machine.ideal_forward, pkcal.Machine.ideal_inverse, pkcal.Machine.ideal_jacobian, pkcal.fit_map,
              pkcal.identify, pkcal.analyze, pkcal.simulate, pkcal.plan, pkcal.measure, pkcal.Map.compensate]:
        assert "mm" in f.__doc__ or "µm" in f.__doc__, f.__name__
