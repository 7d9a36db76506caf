"""Demonstration files: format, round trip, and one clear error per kind of bad file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbc.errors import ConfigError
from wbc.learning import Demonstration, as_demonstrations, load_demo, load_demos, save_demo

HEADER = "t,x,y,z,qx,qy,qz,qw,f"


def _rows(n: int = 30) -> list[list[float]]:
    return [[0.02 * i, 0.6 + 0.001 * i, -0.2, 0.1, 0.0, 1.0, 0.0, 0.0, 20.0 + 0.1 * i]
            for i in range(n)]


def _write(tmp_path: Path, rows: list[list[object]], header: str = HEADER,
           name: str = "demo.csv", comments: str = "# wbc demonstration v1\n") -> Path:
    p = tmp_path / name
    p.write_text(comments + header + "\n" + "\n".join(",".join(str(v) for v in r)
                                                       for r in rows) + "\n")
    return p


def _error(path: Path) -> ConfigError:
    with pytest.raises(ConfigError) as info:
        load_demo(path)
    return info.value


def test_csv_loads_with_units_and_columns_in_any_order(tmp_path: Path) -> None:
    rows = [[r[8], r[0], r[3], r[2], r[1], r[5], r[4], r[6], r[7], 1.0] for r in _rows()]
    p = _write(tmp_path, rows, header="f,t,z,y,x,qy,qx,qz,qw,extra")
    d = load_demo(p)
    assert d.n_samples == 30 and d.duration == pytest.approx(0.58)
    np.testing.assert_allclose(d.position[3], [0.603, -0.2, 0.1])
    np.testing.assert_allclose(d.quaternion[0], [0.0, 1.0, 0.0, 0.0])
    assert d.force[2] == pytest.approx(20.2)
    assert d.source == str(p)


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_round_trip(tmp_path: Path, suffix: str, demos4) -> None:
    d = demos4[1]
    back = load_demo(save_demo(d, tmp_path / f"d{suffix}"))
    np.testing.assert_array_equal(back.t, d.t)
    np.testing.assert_array_equal(back.position, d.position)
    np.testing.assert_allclose(back.quaternion, d.quaternion, atol=1e-15)
    np.testing.assert_array_equal(back.force, d.force)


def test_folder_of_demos_and_optional_columns(tmp_path: Path, demos4) -> None:
    for i, d in enumerate(demos4):
        save_demo(d, tmp_path / f"carry_{i}.csv")
    assert len(load_demos(tmp_path)) == 4
    p = _write(tmp_path, [r[:4] for r in _rows()], header="t,x,y,z", name="pos_only.csv")
    d = load_demo(p)
    assert d.quaternion is None and d.force is None


def test_quaternions_are_renormalised_and_made_continuous(tmp_path: Path) -> None:
    rows = _rows()
    for i, r in enumerate(rows):
        r[4:8] = [0.0, 1.002, 0.0, 0.0] if i % 2 else [0.0, -1.0, 0.0, 0.0]
    d = load_demo(_write(tmp_path, rows))
    np.testing.assert_allclose(np.linalg.norm(d.quaternion, axis=1), 1.0)
    assert np.all(d.quaternion[:, 1] * d.quaternion[0, 1] > 0)


# ------------------------------------------------------------------ bad files
def test_time_not_increasing(tmp_path: Path) -> None:
    rows = _rows()
    rows[12][0] = rows[11][0]
    e = _error(_write(tmp_path, rows))
    assert e.field == "row 13, column 't'" and e.value == pytest.approx(0.22)
    assert "demo.csv" in str(e) and "strictly increasing" in str(e)


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_nan_or_inf(tmp_path: Path, bad: str) -> None:
    rows = _rows()
    rows[7][2] = bad
    e = _error(_write(tmp_path, rows))
    assert e.field == "row 8, column 'y'"
    assert "not finite" in str(e) and bad.lstrip("-") in str(e).lower()


def test_too_few_samples(tmp_path: Path) -> None:
    e = _error(_write(tmp_path, _rows(5)))
    assert e.field == "rows" and e.value == 5 and "too few samples" in str(e)


def test_missing_column(tmp_path: Path) -> None:
    rows = [r[:2] + r[3:] for r in _rows()]
    e = _error(_write(tmp_path, rows, header="t,x,z,qx,qy,qz,qw,f"))
    assert e.field == "column 'y'" and "missing column" in str(e)


def test_partial_quaternion_columns(tmp_path: Path) -> None:
    rows = [r[:7] + r[8:] for r in _rows()]
    e = _error(_write(tmp_path, rows, header="t,x,y,z,qx,qy,qz,f"))
    assert e.field == "column 'qw'"


def test_positions_in_millimetres(tmp_path: Path) -> None:
    rows = _rows()
    for r in rows:
        r[1:4] = [1000.0 * v for v in r[1:4]]
    e = _error(_write(tmp_path, rows))
    assert e.field == "row 30, column 'x'" and e.value == pytest.approx(629.0)
    assert "millimetres" in str(e)


def test_time_in_milliseconds(tmp_path: Path) -> None:
    rows = _rows()
    for r in rows:
        r[0] *= 1000.0 * 30
    e = _error(_write(tmp_path, rows))
    assert e.field == "column 't'" and "milliseconds" in str(e)


def test_force_out_of_range(tmp_path: Path) -> None:
    rows = _rows()
    rows[3][8] = 20000.0  # mN
    e = _error(_write(tmp_path, rows))
    assert e.field == "row 4, column 'f'" and e.value == 20000.0


def test_quaternion_not_unit(tmp_path: Path) -> None:
    rows = _rows()
    rows[9][4:8] = [0.0, 0.5, 0.0, 0.0]
    e = _error(_write(tmp_path, rows))
    assert e.field == "row 10, columns 'qx'..'qw'" and "norm 0.5" in str(e)


def test_cell_not_a_number_and_ragged_row(tmp_path: Path) -> None:
    rows: list[list[object]] = [list(r) for r in _rows()]
    rows[4][3] = "0.1m"
    e = _error(_write(tmp_path, rows))
    assert e.field == "row 5, column 'z'" and e.value == "0.1m"
    assert "line 7" in str(e)  # two header lines above the data
    rows = [list(r) for r in _rows()]
    rows[2] = rows[2][:5]
    e = _error(_write(tmp_path, rows, name="ragged.csv"))
    assert e.field == "row 3" and "ragged.csv" in str(e)


def test_not_a_demo_file(tmp_path: Path) -> None:
    assert "not found" in str(_error(tmp_path / "missing.csv"))
    p = tmp_path / "demo.txt"
    p.write_text("t,x,y,z\n")
    assert "unknown demonstration format" in str(_error(p))
    assert "no header" in str(_error(_write(tmp_path, [], header="", name="empty.csv",
                                            comments="# nothing\n")))
    assert "no data rows" in str(_error(_write(tmp_path, [], name="hdr.csv")))
    q = tmp_path / "dup.csv"
    q.write_text("t,x,y,z,x\n" + "\n".join("0,0,0,0,0" for _ in range(30)))
    assert _error(q).field == "column 'x'"


def test_npz_errors(tmp_path: Path) -> None:
    p = tmp_path / "d.npz"
    np.savez(p, t=np.arange(30.0) * 0.02)
    e = _error(p)
    assert e.field == "array 'position'" and "d.npz" in str(e)
    np.savez(p, t=np.arange(30.0) * 0.02, position=np.zeros((29, 3)))
    assert _error(p).field == "array 'position'"
    pos = np.zeros((30, 3))
    pos[11, 2] = np.nan
    np.savez(p, t=np.arange(30.0) * 0.02, position=pos)
    assert _error(p).field == "row 12, column 'z'"


def test_tuples_are_validated_like_files() -> None:
    t = np.linspace(0.0, 1.0, 50)
    pos = np.zeros((50, 3))
    demos = as_demonstrations([(t, pos, None, np.full(50, 10.0)), (t, pos)])
    assert all(isinstance(d, Demonstration) for d in demos)
    with pytest.raises(ConfigError) as info:
        as_demonstrations([(t[::-1], pos)])
    assert "demos[0]" in str(info.value) and info.value.field == "row 2, column 't'"
