"""A hostile user's inputs: files that are not regular files, outputs that must never be
replaced, numbers at the ends of float64, bare formulas far outside the workspace, and the
errors="nan" path against errors="raise" bit for bit.

A read that would block (a FIFO) or never end (/dev/zero) runs in a child interpreter with
a time and memory limit, so that a regression fails the test instead of hanging the suite.
"""

import os
import pathlib
import subprocess
import sys
import threading
import zlib

import numpy as np
import pytest

import pkcal

CHUNK = 4096  # pkcal_core::batch::CHUNK: rows per parallel task
KINDS = ["scissor-2015", "linear-delta", "stewart"]


def run_child(code, timeout=60):
    """Runs `code` in a child interpreter limited to 2 GiB of address space; its output."""
    prelude = "import resource; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
    r = subprocess.run(
        [sys.executable, "-c", prelude + code], capture_output=True, text=True, timeout=timeout
    )
    assert r.returncode == 0, r.stderr
    return r.stdout.strip()


def raised(call):
    """The child code that prints the class and message of what `call` raises."""
    return (
        "import pkcal, pathlib\n"
        f"try:\n    {call}\n    print('no exception')\n"
        "except BaseException as e:\n    print(type(e).__name__, e)\n"
    )


@pytest.fixture()
def a_map():
    real = pkcal.Machine("scissor", errors={"e1": 3.73, "h1": -0.05})
    nominal = real.nominal()
    poses = pkcal.plan(nominal, grid=(9, 9), region=(150, 550, 200, 400))
    commands = nominal.ideal_inverse(poses)
    return pkcal.fit_map(nominal, commands, pkcal.measure(real, commands, noise_um=5, seed=3))


@pytest.mark.parametrize("reader", ["pkcal.Machine.from_toml({p!r})", "pkcal.Map.load({p!r})",
                                    "pkcal.Machine.from_toml(pathlib.Path({p!r}))",
                                    "pkcal.simulate(scenario=pathlib.Path({p!r}))"])
def test_a_fifo_is_refused_by_name_not_read_forever(tmp_path, reader):
    fifo = tmp_path / "input.fifo"
    os.mkfifo(fifo)
    out = run_child(raised(reader.format(p=str(fifo))), timeout=30)
    assert out.startswith("OSError"), out
    assert f"cannot read {fifo}: it is a FIFO, not a regular file" in out


@pytest.mark.parametrize("name", ["/dev/zero", "link"])
def test_dev_zero_is_refused_before_it_is_read(tmp_path, name):
    path = "/dev/zero"
    if name == "link":
        path = str(tmp_path / "zero.toml")
        os.symlink("/dev/zero", path)
    for reader in ["pkcal.Machine.from_toml({p!r})", "pkcal.Map.load({p!r})"]:
        out = run_child(raised(reader.format(p=path)), timeout=30)
        assert out == f"OSError cannot read {path}: it is a device, not a regular file: " \
            "pkcal reads inputs from regular files only", out


def test_a_folder_and_an_empty_path_are_refused_by_name(tmp_path):
    with pytest.raises(OSError, match=r"it is a folder, not a regular file"):
        pkcal.Machine.from_toml(tmp_path)
    with pytest.raises(OSError, match=r"it is a folder, not a regular file"):
        pkcal.Map.load(str(tmp_path))
    with pytest.raises(OSError, match="an empty path: name the file to read"):
        pkcal.Map.load("")


def test_invalid_utf8_names_the_byte_from_1(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"[geometry]\n\xff\n")
    with pytest.raises(OSError, match=r"is not UTF-8 text \(byte 12 is invalid\): save it as UTF-8"):
        pkcal.Machine.from_toml(bad)


def no_temporaries(folder):
    return [p.name for p in pathlib.Path(folder).iterdir() if ".tmp-" in p.name]


def test_save_never_replaces_what_is_not_a_regular_file(a_map, tmp_path):
    fifo, folder = tmp_path / "out.fifo", tmp_path / "folder"
    os.mkfifo(fifo)
    folder.mkdir()
    targets = {fifo: "a FIFO", folder: "a folder"}
    if os.geteuid() == 0:  # a device node of our own (never the machine's /dev)
        dev = tmp_path / "null"
        os.mknod(dev, 0o666 | 0o020000, os.makedev(1, 3))
        targets[dev] = "a device"
    for path, kind in targets.items():
        for overwrite in (False, True):
            with pytest.raises(OSError, match=f"is {kind}, not a regular file: pkcal writes to regular files only"):
                a_map.save(path, overwrite=overwrite)
    assert fifo.is_fifo() and folder.is_dir() and not any(folder.iterdir())
    if os.geteuid() == 0:
        assert dev.is_char_device()
    assert no_temporaries(tmp_path) == []


def test_save_through_a_symbolic_link_replaces_its_target_and_keeps_the_link(a_map, tmp_path):
    data, link = tmp_path / "data.json", tmp_path / "link.json"
    data.write_text("old")
    link.symlink_to("data.json")
    with pytest.raises(OSError, match=r"link.json \(a symbolic link to .*data.json\) exists already"):
        a_map.save(link)
    assert data.read_text() == "old"
    a_map.save(link, overwrite=True)
    assert link.is_symlink() and data.read_text() == a_map.to_json()
    assert pkcal.Map.load(link).to_json() == a_map.to_json()
    assert no_temporaries(tmp_path) == []


def test_a_link_to_nothing_is_written_through_only_when_asked(a_map, tmp_path):
    link = tmp_path / "dangling.json"
    link.symlink_to("nowhere.json")
    with pytest.raises(OSError, match="which does not exist: pass overwrite=True to write through the link"):
        a_map.save(link)
    assert link.is_symlink() and not (tmp_path / "nowhere.json").exists()
    a_map.save(link, overwrite=True)
    assert link.is_symlink() and (tmp_path / "nowhere.json").read_text() == a_map.to_json()


def test_save_to_an_empty_path_or_a_missing_folder_says_so(a_map, tmp_path):
    with pytest.raises(OSError, match="an empty path: name the file to write"):
        a_map.save("")
    with pytest.raises(OSError, match=r"cannot create a temporary file in .*missing: No such file"):
        a_map.save(tmp_path / "missing" / "map.json")


def test_concurrent_saves_from_threads_never_mix_their_files(a_map, tmp_path):
    errors = []

    def save(k):
        try:
            a_map.save(tmp_path / f"map{k % 4}.json", overwrite=True)
        except BaseException as e:  # noqa: BLE001 - collected for the assertion below
            errors.append(e)

    threads = [threading.Thread(target=save, args=(k,)) for k in range(32)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    for k in range(4):
        assert (tmp_path / f"map{k}.json").read_text() == a_map.to_json()
    assert no_temporaries(tmp_path) == []


def test_new_saves_racing_for_one_name_leave_one_winner(a_map, tmp_path):
    target = tmp_path / "new.json"
    outcomes = []

    def save():
        try:
            a_map.save(target)
            outcomes.append("saved")
        except OSError as e:
            outcomes.append(str(e))

    threads = [threading.Thread(target=save) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert outcomes.count("saved") == 1, outcomes
    assert all("exists already" in o or "created meanwhile" in o for o in outcomes if o != "saved")
    assert target.read_text() == a_map.to_json()
    assert no_temporaries(tmp_path) == []


@pytest.mark.parametrize("kind", KINDS)
def test_huge_and_subnormal_numbers_are_written_short_in_messages(kind):
    m = pkcal.Machine(kind)
    width = len(m.pose_axes)
    with pytest.raises(pkcal.KinematicsError) as e:
        m.ideal_inverse(np.full((1, width), 1e308))
    assert f"target ({', '.join(m.pose_axes)}) = ({', '.join(['1e308'] * width)})" in str(e.value)
    n = len(m.command_axes)
    with pytest.raises(pkcal.KinematicsError) as e:
        m.forward([[1e-320] + [1e308] * (n - 1)])
    assert f"= ({', '.join(['1e-320'] + ['1e308'] * (n - 1))})" in str(e.value)


BARE_OUTSIDE = [  # check=False far outside the workspace: formulas that gave inf silently
    ("scissor-2015", "ideal_forward", 1e308),
    ("stewart", "ideal_inverse", 1e308),
    ("stewart", "inverse", 1e308),
]


@pytest.mark.parametrize("kind,op,value", BARE_OUTSIDE)
def test_a_bare_formula_never_returns_inf_as_a_value(kind, op, value):
    m = pkcal.Machine(kind)
    width = len(m.pose_axes if "inverse" in op else m.command_axes)
    good = pkcal.plan(m, random=3, seed=2)
    if "inverse" not in op:
        good = m.ideal_inverse(good)
    rows = np.vstack([good, np.full((1, width), value)])
    with pytest.raises(pkcal.KinematicsError, match=r"^row 3: .* is not finite") as e:
        getattr(m, op)(rows, check=False)
    assert e.value.row == 3
    values, ok = getattr(m, op)(rows, check=False, errors="nan")
    assert ok.tolist() == [True, True, True, False]
    assert np.isnan(values[3]).all() and np.isfinite(values[:3]).all()
    assert np.array_equal(values[:3], getattr(m, op)(good, check=False))


def kind_rows(kind, n, op, seed):
    nominal = pkcal.Machine(kind)
    rng = np.random.default_rng(seed)
    real = nominal.with_params(rng.normal(0, 1e-3, len(nominal.param_names)).tolist())
    poses = pkcal.plan(nominal, random=256, seed=seed)
    rows = poses if "inverse" in op else nominal.ideal_inverse(poses)
    return real, rows[rng.integers(0, len(rows), n)]


OPS = ["forward", "ideal_forward", "ideal_inverse", "inverse", "jacobian"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("op", OPS)
@pytest.mark.parametrize("check", [True, False])
def test_errors_nan_equals_errors_raise_bit_for_bit(kind, op, check):
    n = 2 * CHUNK + 77 if kind != "stewart" or op in ("ideal_inverse", "inverse") else CHUNK + 9
    real, rows = kind_rows(kind, n, op, seed=5)
    f = getattr(real, op)
    values, ok = f(rows, check=check, errors="nan")
    assert ok.mean() > 0.9  # the real machine may leave a few targets at the edge
    if not ok.all():  # raise names the first of them
        with pytest.raises(pkcal.KinematicsError) as e:
            f(rows, check=check)
        assert e.value.row == np.flatnonzero(~ok)[0]
        assert np.isnan(values[~ok]).all()
    assert np.array_equal(values[ok], f(rows[ok], check=check), equal_nan=False)
    strided = np.repeat(rows, 2, axis=0)[::2]
    assert np.array_equal(f(strided, check=check, errors="nan")[0], values, equal_nan=True)


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("op", ["forward", "ideal_inverse"])
def test_errors_nan_with_failing_rows_in_one_chunk_keeps_the_others_exact(kind, op):
    n = CHUNK + 50
    real, rows = kind_rows(kind, n, op, seed=9)
    bad = [3, CHUNK + 1, CHUNK + 49]
    rows = rows.copy()
    rows[bad] = np.nan
    values, ok = getattr(real, op)(rows, errors="nan")
    assert np.flatnonzero(~ok).tolist() == bad
    assert np.isnan(values[bad]).all()
    good = np.delete(np.arange(n), bad)
    assert np.array_equal(values[good], getattr(real, op)(rows[good]))


@pytest.mark.parametrize("kind", KINDS)
def test_threads_calling_at_once_get_the_serial_results(kind):
    real, rows = kind_rows(kind, CHUNK + 3, "forward" if kind != "stewart" else "ideal_inverse", seed=4)
    op = "forward" if kind != "stewart" else "ideal_inverse"
    serial = getattr(real, op)(rows)
    results = [None] * 6

    def work(k):
        results[k] = getattr(real, op)(rows, errors="nan" if k % 2 else "raise")

    threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for k, r in enumerate(results):
        got = r[0] if k % 2 else r
        assert np.array_equal(got, serial)


def test_a_bool_is_not_a_number_of_mm():
    with pytest.raises(TypeError, match=r"geometry key `link_length`: expected a number or a list"):
        pkcal.Machine("scissor", link_length=True)
    with pytest.raises(TypeError, match=r"geometry key `stroke`\[1\]: expected a number \(mm\), got bool"):
        pkcal.Machine("scissor", stroke=[0.0, True])
    with pytest.raises(TypeError, match=r"errors\[\"e1\"\]: expected a number .*, got bool"):
        pkcal.Machine("scissor", errors={"e1": True})
    m = pkcal.Machine("linear-delta")
    with pytest.raises(TypeError, match=r"params\[\"arm_a\"\]: expected a number .*, got bool"):
        m.with_params(arm_a=np.True_)
    with pytest.raises(TypeError, match=r"params\[\"radius_a\"\]: expected a number .*, got str"):
        m.with_params({"radius_a": "1"})
    with pytest.raises(TypeError, match=r"params\[2\] \(radius_c\): expected a number .*, got str"):
        m.with_params([0.0, 0.0, "x"] + [0.0] * (len(m.param_names) - 3))
    assert m.with_params(np.zeros(len(m.param_names))) == m  # NumPy numbers still count
    assert pkcal.Machine("scissor", link_length=np.float64(200), stroke=np.array([0.0, 600.0]))


@pytest.mark.parametrize("kind", KINDS)
def test_plans_and_measurements_too_large_to_hold_are_refused_before_allocating(kind):
    m = pkcal.Machine(kind)
    sides = 2 if kind == "scissor-2015" else 3
    code = (
        "import pkcal\nm = pkcal.Machine(%r)\n"
        "for call in [lambda: pkcal.plan(m, grid=(10**6,) * %d), lambda: pkcal.plan(m, random=10**12),\n"
        "             lambda: pkcal.measure(m, m.ideal_inverse(pkcal.plan(m, random=5, seed=1)), repeats=10**9)]:\n"
        "    try:\n        call()\n        print('no exception')\n"
        "    except BaseException as e:\n        print(type(e).__name__, e)\n"
    ) % (kind, sides)
    lines = run_child(code, timeout=60).splitlines()
    assert lines[0] == f"ValueError grid=({', '.join(['1000000'] * sides)}): at most 1000 per side and 1000000 poses in all"
    assert lines[1] == "ValueError random=1000000000000: at most 1000000 poses"
    assert lines[2].startswith("ValueError repeats=1000000000: 5 commands read 1000000000 times make more than")
    with pytest.raises(ValueError, match=r"\(margin 1e308 mm\)"):
        pkcal.plan(m, random=5, margin=1e308)


def test_an_empty_or_cut_map_file_names_line_and_column_from_1(tmp_path):
    empty = tmp_path / "empty.json"
    empty.write_text("")
    with pytest.raises(pkcal.MapFileError, match=r"^.*empty.json:1:1: not a valid map file: EOF while parsing a value$"):
        pkcal.Map.load(empty)
    cut = tmp_path / "cut.json"
    cut.write_text('{\n  "format": ')
    with pytest.raises(pkcal.MapFileError, match=r"cut.json:2:[1-9][0-9]*: not a valid map file: EOF while parsing a value$"):
        pkcal.Map.load(cut)


HOSTILE_VALUES = np.array([np.nan, np.inf, -np.inf, 1e308, -1e308, 1e-320, -0.0, 0.0, 1e16, -1e3])


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("op", OPS + ["ideal_jacobian", "param_jacobian"])
@pytest.mark.parametrize("check", [True, False])
def test_property_any_rows_give_finite_values_or_a_named_row(kind, op, check):
    """Random batches mixing valid rows with NaN, inf, ±1e308, subnormals, -0 and far
    values: errors="nan" gives finite rows where ok and NaN rows elsewhere, and
    errors="raise" gives the same values or raises naming the first failing row."""
    real, valid = kind_rows(kind, 64, op, seed=11)
    rng = np.random.default_rng(zlib.crc32(f"{kind} {op} {check}".encode()))
    f = getattr(real, op)
    for _ in range(8):
        rows = valid[rng.integers(0, len(valid), 40)].copy()
        spoilt = rng.random(rows.shape) < 0.03
        rows[spoilt] = rng.choice(HOSTILE_VALUES, spoilt.sum())
        values, ok = f(rows, check=check, errors="nan")
        assert np.isfinite(values[ok]).all()
        assert np.isnan(values[~ok]).all()
        if ok.all():
            assert np.array_equal(f(rows, check=check), values)
            continue
        with pytest.raises(pkcal.KinematicsError) as e:
            f(rows, check=check)
        first = int(np.flatnonzero(~ok)[0])
        assert e.value.row == first and str(e.value).startswith(f"row {first}: ")


@pytest.mark.parametrize("call", ["pkcal.fit_map(nom, q, p)", "pkcal.fit_map(nom, q, p, method='rbf')",
                                  "pkcal.identify(nom, q, p)"])
def test_one_pose_measured_thirty_times_is_refused_not_fitted_forever(call):
    """The CLI's plausibility check runs first (`pkcal calibrate` refuses the same file):
    without it the fit's gross-error test never returned on these data."""
    code = (
        "import numpy as np, pkcal\nnom = pkcal.Machine('scissor')\n"
        "q = np.repeat([[5.96, 220.70]], 30, axis=0)\np = pkcal.measure(nom, q, noise_um=2, seed=1)\n"
        + raised(call).split("\n", 1)[1]
    )
    out = run_child(code, timeout=60)
    assert out == ("CalibrationError measured (rows from 1): all 30 measurements command one and the "
                   "same pose: nothing can be calibrated from them; measure poses spread over the workspace"), out
