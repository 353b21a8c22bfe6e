"""The ``bearingjax`` command line, run as a real process (``python -m bearingjax``) on the
example files: exit codes, the numbers in its outputs, failure messages, ``--help``.

Each subprocess pays the JAX start-up (~3-5 s); they share one temporary compilation cache."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import bearingjax as bj
from bearingjax._cli import main

ROOT = Path(__file__).resolve().parent.parent
CASE1 = str(ROOT / "examples" / "jang_jeong_2004_case1.toml")


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("jaxcache")


def run(args, cache, timeout=600):
    env = dict(os.environ, BEARINGJAX_CACHE_DIR=str(cache), PYTHONPATH=str(ROOT))
    return subprocess.run(
        [sys.executable, "-m", "bearingjax", *args],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=timeout,
    )


def json_strings(obj):
    if isinstance(obj, str):
        yield obj
    elif isinstance(obj, dict):
        for k, v in obj.items():
            yield k
            yield from json_strings(v)
    elif isinstance(obj, list):
        for v in obj:
            yield from json_strings(v)


def assert_no_absolute_paths(folder, tmp_path):
    """No string in the JSON files the command line wrote under `folder` is an absolute path
    or names the temporary folder (result files move with their folder)."""
    files = sorted(Path(folder).rglob("*.json"))
    assert files
    for f in files:
        for text in json_strings(json.loads(f.read_text())):
            assert not text.startswith("/") and str(tmp_path) not in text, (f.name, text)
            assert not re.match(r"^[A-Za-z]:[\\/]", text), (f.name, text)  # Windows


PROGRESS = re.compile(r"^(simulate|monte_carlo): \d+ % \(")


def progress_lines(stderr, label):
    """The plain progress lines (stderr is not a terminal here): start, every 10 %, end."""
    assert "\r" not in stderr, stderr[-2000:]
    lines = [x for x in stderr.splitlines() if PROGRESS.match(x)]
    assert all(x.startswith(f"{label}: ") for x in lines), lines
    assert lines and lines[0].startswith(f"{label}: 0 % ") and " 100 % " in lines[-1], lines
    return lines


def test_operating_point_of_the_paper(tmp_path, cache):
    r = run(["operating-point", CASE1, "--out", str(tmp_path)], cache)
    assert r.returncode == 0, r.stderr
    assert ("compiling" in r.stderr or "preparing" in r.stderr) and str(cache) in r.stderr
    out = json.loads((tmp_path / "operating_point.json").read_text())
    for b in out["bearings"]:  # README quickstart: 78.43 and 515.62 Hz, 50.6 / 22.9 deg
        assert b["cage_frequency_hz"] == pytest.approx(78.43, abs=0.005)
        assert b["ball_spin_frequency_hz"] == pytest.approx(515.62, abs=0.005)
        assert b["inner_contact_angle_deg"] == pytest.approx(50.59, abs=0.01)
    assert "cage 78.43 Hz" in r.stdout
    assert any(cache.iterdir())  # the persistent cache was written


@pytest.mark.slow
def test_simulate_end_to_end(tmp_path, cache):
    r = run(
        [
            "simulate",
            CASE1,
            "--duration",
            "0.01",
            "--transient",
            "0.002",
            "--channels",
            "Fz[0],x",
            "--out",
            str(tmp_path),
            "--no-plots",
        ],
        cache,
    )
    assert r.returncode == 0, r.stderr
    sig = np.load(tmp_path / "signals.npz")
    assert sig["time_s"].shape == (200,) and set(sig.files) == {"time_s", "Fz[0]", "x"}
    # the left bearing carries the 10 kN preload (its axial load on the rotor, +z)
    assert np.mean(sig["Fz[0]"]) == pytest.approx(1e4, rel=1e-3)
    assert np.max(np.abs(sig["x"])) < 1e-6  # micrometre-scale vibration
    spec = np.loadtxt(tmp_path / "spectra.csv", delimiter=",", skiprows=1)
    assert spec[1, 0] == pytest.approx(100.0)  # 1/duration resolution
    peaks = json.loads((tmp_path / "peaks.json").read_text())
    assert set(peaks) == {"Fz[0]", "x"} and all("label" in p for p in peaks["Fz[0]"])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["samples"] == 200 and summary["steps"] > 0
    assert "simulated 0.01 s" in r.stdout
    # not a terminal: a few plain lines, not a redrawn bar
    lines = progress_lines(r.stderr, "simulate")
    assert 3 <= len(lines) <= 12, lines
    done, total = re.match(
        r"^simulate: 100 % \((\S+) of (\S+) s simulated, \d+\.\d s\)$", lines[-1]
    ).groups()
    assert done == total and float(total) == pytest.approx(0.012, abs=1e-4)
    assert summary["config"] == os.path.relpath(CASE1, tmp_path)
    assert_no_absolute_paths(tmp_path, tmp_path)


@pytest.mark.slow
def test_second_run_uses_the_cache(tmp_path, cache):
    """The second identical run finds every compiled program in the persistent cache: it adds
    no entry (a timing comparison would depend on the machine's load)."""

    def entries():
        return {p.name for p in cache.rglob("*") if p.is_file() and not p.name.endswith("-atime")}

    counts = []
    for i in range(2):
        r = run(
            [
                "simulate",
                CASE1,
                "--duration",
                "0.01",
                "--out",
                str(tmp_path / str(i)),
                "--no-plots",
                "--channels",
                "Fz[0]",
            ],
            cache,
        )
        assert r.returncode == 0, r.stderr
        counts.append(entries())
    assert counts[0], "the first run wrote no compiled program to the cache"
    assert counts[1] == counts[0], sorted(counts[1] - counts[0])


def test_failures_exit_with_the_reason(tmp_path, cache):
    bad = tmp_path / "bad.toml"
    bad.write_text(Path(CASE1).read_text().replace("preload_n", "preload_N"))
    r = run(["modes", str(bad)], cache)
    assert r.returncode == 2
    assert "unknown key 'preload_N'; did you mean 'preload_n'" in r.stderr


def test_physics_failure_exits_1(tmp_path, capsys):
    # at 300000 rpm the centrifugal force leaves no preload equilibrium
    code = main(
        ["operating-point", CASE1, "--speed-rpm", "300000", "--no-cache", "--out", str(tmp_path)]
    )
    err = capsys.readouterr().err
    assert code == 1 and "preload" in err and "centrifugal force" in err, err


def test_version_and_help(capsys):
    r = subprocess.run(
        [sys.executable, "-m", "bearingjax", "--version"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=dict(os.environ, PYTHONPATH=str(ROOT)),
    )
    assert r.returncode == 0 and r.stdout.strip() == f"bearingjax {bj.__version__}"
    for cmd, words in (
        ("simulate", ["signals.npz", "peaks.json", "--duration", "example:"]),
        ("modes", ["--campbell", "campbell.csv"]),
        ("identify", ["[identification]", "Exit 1"]),
        ("export-ross", ["tilt", "extrapolates"]),
        ("operating-point", ["operating_point.json", "--speed-rpm"]),
    ):
        with pytest.raises(SystemExit) as e:
            main([cmd, "--help"])
        assert e.value.code == 0
        text = capsys.readouterr().out
        for w in words:
            assert w in text, (cmd, w)


def test_forward_model_option(capsys):
    from bearingjax._cli import build_parser

    p = build_parser()
    for cmd in ("monte-carlo", "identify"):
        assert p.parse_args([cmd, CASE1, "--method", "spectral"]).method == "spectral"
        assert p.parse_args([cmd, CASE1]).method is None  # the study file's (default "time")
    with pytest.raises(SystemExit):
        p.parse_args(["monte-carlo", CASE1, "--method", "fft"])
    assert "invalid choice: 'fft'" in capsys.readouterr().err


def test_monte_carlo_needs_its_table(capsys):
    assert main(["monte-carlo", CASE1, "--no-cache"]) == 2
    assert "no [monte_carlo] table" in capsys.readouterr().err


@pytest.mark.slow
def test_monte_carlo_end_to_end(tmp_path, cache):
    """The shipped tolerance study, 4 samples of 4 ms: per-sample table, summary, figure; a
    second run resumes from the store and gives the same table."""
    cfg = str(ROOT / "examples" / "monte_carlo_tolerance.toml")
    args = [
        "monte-carlo",
        cfg,
        "--samples",
        "4",
        "--duration",
        "0.004",
        "--transient",
        "0.002",
        "--out",
        str(tmp_path),
    ]
    r = run(args, cache)
    assert r.returncode == 0, r.stderr
    table = dict(np.load(tmp_path / "monte_carlo_table.npz"))
    assert table["index"].tolist() == [0, 1, 2, 3]
    v = table["b0.velocity_radial.high"]
    assert np.all(np.isfinite(v) & (v > 0)), v
    summary = json.loads((tmp_path / "monte_carlo_summary.json").read_text())
    assert summary["samples"] == 4 and (tmp_path / "monte_carlo_levels.png").stat().st_size > 0
    assert summary["store"] == "store"
    pr = summary["summary"]["_pass_rate"]  # the file's one limit, 200 um/s in the high band
    assert (pr["n"], pr["k"]) == (4, int(np.sum(v <= 2e-4))) and pr["low"] <= pr["p"] <= pr["high"]
    try:
        import pyarrow.parquet as pq
    except ImportError:
        pass
    else:  # the same table for pandas, polars, DuckDB
        pt = pq.read_table(tmp_path / "monte_carlo_table.parquet").to_pydict()
        assert pt["index"] == [0, 1, 2, 3] and pt["b0.velocity_radial.high"] == v.tolist()
    assert_no_absolute_paths(tmp_path, tmp_path)
    assert len(progress_lines(r.stderr, "monte_carlo")) <= 12
    r2 = run(args, cache)
    assert r2.returncode == 0, r2.stderr
    again = dict(np.load(tmp_path / "monte_carlo_table.npz"))
    np.testing.assert_array_equal(again["b0.velocity_radial.high"], v)


def test_missing_file_and_bad_grid(tmp_path, capsys):
    assert main(["modes", str(tmp_path / "nope.toml"), "--no-cache"]) == 2
    assert "No such file" in capsys.readouterr().err
    assert (
        main(["export-ross", CASE1, "--no-cache", "--speeds-rpm", "1:2", "--out", str(tmp_path)])
        == 2
    )
    assert "not 'start:stop:count'" in capsys.readouterr().err


# Slow (a CLI run of the ROSS export; tests/test_ross.py checks its physics): under 5 min.
@pytest.mark.slow
def test_export_ross(tmp_path, capsys):
    pytest.importorskip("ross")
    assert (
        main(
            [
                "export-ross",
                CASE1,
                "--no-cache",
                "--speeds-rpm",
                "9000,10000,11000,12000",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    d = json.loads((tmp_path / "bearing_coefficients.json").read_text())
    k = np.asarray(bj.bearing_stiffness(bj.presets.jang_jeong_2004()))
    assert d["bearings"][0]["kxx"][1] == pytest.approx(k[0, 0, 0], rel=1e-12)
    assert d["bearings"][1]["kzz"][1] == pytest.approx(k[1, 2, 2], rel=1e-12)
    import ross

    el = ross.BearingElement.load(tmp_path / "ross_bearing_0.toml")
    assert el.K(10000 * np.pi / 30)[0, 0] == pytest.approx(k[0, 0, 0], rel=1e-6)


# Slow (compiles a Campbell sweep through the CLI): default suite under 5 min.
@pytest.mark.slow
def test_modes_and_campbell(tmp_path, capsys):
    code = main(
        [
            "modes",
            CASE1,
            "--no-cache",
            "--campbell",
            "0,10000",
            "--no-plots",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    modes = {
        m["name"]: m["frequency_hz"]
        for m in json.loads((tmp_path / "modes.json").read_text())["modes"]
    }
    # README: rocking 626/714 Hz, radial 1989 Hz (x2), axial 2534 Hz at 10000 rpm
    assert modes["backward rocking"] == pytest.approx(626.33, abs=0.01)
    assert modes["forward rocking"] == pytest.approx(714.49, abs=0.01)
    assert modes["axial"] == pytest.approx(2534.33, abs=0.01)
    camp = np.genfromtxt(tmp_path / "campbell.csv", delimiter=",", names=True)
    assert camp["speed_rpm"].tolist() == [0.0, 10000.0]
    assert camp["forward_rocking"][1] == pytest.approx(modes["forward rocking"], rel=1e-12)
    # at rest the rocking pair is one degenerate mode; at speed it splits (gyroscopic)
    split = camp["forward_rocking"] - camp["backward_rocking"]
    assert split[0] == 0.0 and split[1] > 80.0


@pytest.mark.slow
def test_identify_twin(tmp_path, cache):
    # examples/twin_case1_measured.csv: case 1 "measured" by bearingjax (0.03 s at 10 kHz)
    r = run(
        [
            "identify",
            str(ROOT / "examples" / "identify_twin_case1.toml"),
            "--out",
            str(tmp_path),
            "--no-plots",
        ],
        cache,
    )
    assert r.returncode == 0, r.stderr
    d = json.loads((tmp_path / "identification.json").read_text())
    assert d["converged"]
    assert_no_absolute_paths(tmp_path, tmp_path)
    for u in d["unknowns"]:
        assert u["value_si"] == pytest.approx(1e-6, rel=1e-4)


def test_result_files_hold_no_absolute_paths(tmp_path):
    """The study file is recorded relative to the output folder, e.g. ``"../case1.toml"``."""
    study = tmp_path / "case1.toml"
    shutil.copy(CASE1, study)
    out = tmp_path / "out"
    for cmd in (["operating-point"], ["modes"], ["export-ross", "--no-ross"]):
        assert main([cmd[0], str(study), *cmd[1:], "--no-cache", "-q", "--out", str(out)]) == 0
    names = {f.name for f in out.glob("*.json")}
    assert names == {"operating_point.json", "modes.json", "bearing_coefficients.json"}
    for f in names:
        assert json.loads((out / f).read_text())["config"] == "../case1.toml"
    assert_no_absolute_paths(out, tmp_path)
