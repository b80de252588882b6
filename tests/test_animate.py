"""`bcre-mol animate` and `bcre-mol run --animate`: GIF, HTML, MP4 (with ffmpeg), bad paths."""
from __future__ import annotations

import re
import shutil
from pathlib import Path

import netCDF4
import numpy as np
import pytest
from PIL import Image, ImageChops

from bcre_mol.cli import main
from bcre_mol.plotting.figures import ANIMATION_DPI, ANIMATION_SIZE

TIMES = 6
FAST = ["--quiet", "--set", "grid.cells=40", "--set", "time.t_end=0.6",
        "--set", f"time.outputs={TIMES}"]
PIXELS = (round(ANIMATION_SIZE[0] * ANIMATION_DPI), round(ANIMATION_SIZE[1] * ANIMATION_DPI))


def _files(folder: Path):
    return sorted(p.name for p in folder.iterdir())


def _one_error_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.fixture(scope="module")
def result(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "run.nc"
    assert main(["run", "-o", str(out), *FAST]) == 0
    return out


def _gif_frames(path: Path) -> list[Image.Image]:
    with Image.open(path) as im:
        assert im.format == "GIF"
        frames = []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(im.convert("RGB"))
        return frames


@pytest.mark.slow
def test_animate_gif_one_frame_per_output_time(result, tmp_path, capsys):
    out = tmp_path / "a.gif"
    assert main(["animate", str(result), "-o", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    frames = _gif_frames(out)
    assert len(frames) == TIMES
    assert all(frame.size == PIXELS for frame in frames)
    # the rolling layer moves and the title shows another time: no two frames alike
    for first, second in zip(frames, frames[1:]):
        assert ImageChops.difference(first, second).getbbox() is not None
    assert _files(tmp_path) == ["a.gif"]                  # no temporary file left


def test_animate_default_name_and_frame_cap(result, tmp_path):
    src = tmp_path / "b.nc"
    shutil.copy(result, src)
    assert main(["animate", str(src), "--frames", "3", "--fps", "4"]) == 0
    assert _files(tmp_path) == ["b.gif", "b.nc"]
    with Image.open(tmp_path / "b.gif") as im:
        assert im.n_frames == 3
        assert im.info["duration"] == 250                # ms per frame at 4 frames/s


def test_animate_html_player(result, tmp_path):
    out = tmp_path / "a.html"
    assert main(["animate", str(result), "-o", str(out)]) == 0
    html = out.read_text()
    frames = re.findall(r'frames\[(\d+)\] = "data:image/png;base64,', html)
    assert sorted(int(k) for k in frames) == list(range(TIMES))


def test_run_animate_after_the_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", *FAST, "--animate", "movie.gif"]) == 0
    assert _files(tmp_path) == ["avalanche.nc", "movie.gif"]
    assert len(_gif_frames(tmp_path / "movie.gif")) == TIMES


@pytest.mark.parametrize("name", ["movie.avi", "movie", "movie.png"])
def test_run_animate_bad_suffix_refused_before_the_run(tmp_path, monkeypatch, capsys, name):
    monkeypatch.chdir(tmp_path)
    assert main(["run", *FAST, "--animate", name]) == 2
    line = _one_error_line(capsys)
    assert "--animate" in line and ".gif" in line and ".html" in line
    assert _files(tmp_path) == []                        # not even the netCDF file


def test_animate_unwritable_place_exit_2(result, tmp_path, capsys):
    (tmp_path / "a-file").write_text("not a folder")
    (tmp_path / "folder.gif").mkdir()
    for target in (tmp_path / "a-file" / "sub" / "a.gif", tmp_path / "folder.gif"):
        assert main(["animate", str(result), "-o", str(target)]) == 2
        assert str(target) in _one_error_line(capsys)
    assert _files(tmp_path) == ["a-file", "folder.gif"]
    assert list((tmp_path / "folder.gif").iterdir()) == []


def test_animate_bad_suffix_exit_2(result, tmp_path, capsys):
    assert main(["animate", str(result), "-o", str(tmp_path / "a.jpeg")]) == 2
    assert "a.jpeg" in _one_error_line(capsys)
    assert _files(tmp_path) == []


@pytest.mark.parametrize("argv,needle", [
    (["--fps", "0"], "--fps"),
    (["--fps", "nan"], "--fps"),
    (["--frames", "0"], "--frames"),
])
def test_animate_bad_options_exit_2(result, tmp_path, capsys, argv, needle):
    assert main(["animate", str(result), "-o", str(tmp_path / "a.gif"), *argv]) == 2
    assert needle in _one_error_line(capsys)
    assert _files(tmp_path) == []


def test_animate_missing_or_foreign_file_exit_2(tmp_path, capsys):
    assert main(["animate", str(tmp_path / "nope.nc")]) == 2
    assert "nope.nc" in _one_error_line(capsys)
    foreign = tmp_path / "other.nc"
    with netCDF4.Dataset(foreign, "w") as nc:
        nc.createDimension("q", 2)
        nc.createVariable("a", "f8", ("q",))[:] = [1.0, 2.0]
    assert main(["animate", str(foreign)]) == 2
    assert "not a bcre-mol result" in _one_error_line(capsys)
    assert _files(tmp_path) == ["other.nc"]


def test_mp4_without_ffmpeg_is_one_line(result, tmp_path, monkeypatch, capsys):
    empty = tmp_path / "empty-bin"
    empty.mkdir()
    monkeypatch.setenv("PATH", str(empty))
    assert main(["animate", str(result), "-o", str(tmp_path / "a.mp4")]) == 2
    line = _one_error_line(capsys)
    assert "ffmpeg" in line and "a.mp4" in line
    assert main(["run", *FAST, "-o", str(tmp_path / "r.nc"), "--animate",
                 str(tmp_path / "r.mp4")]) == 2
    assert "--animate" in _one_error_line(capsys)
    assert _files(tmp_path) == ["empty-bin"]


def test_mp4_with_the_ffmpeg_of_this_machine(result, tmp_path, capsys):
    """Written when ffmpeg is on PATH; refused with one line when it is not."""
    out = tmp_path / "a.mp4"
    code = main(["animate", str(result), "-o", str(out)])
    if shutil.which("ffmpeg"):
        assert code == 0
        assert out.read_bytes()[4:8] == b"ftyp"          # an ISO media (MP4) file
    else:
        assert code == 2 and "ffmpeg" in _one_error_line(capsys)
        assert _files(tmp_path) == []


def test_animate_reads_files_with_the_old_name_r(result, tmp_path):
    old = tmp_path / "old.nc"
    shutil.copy(result, old)
    with netCDF4.Dataset(old, "a") as nc:
        nc.renameVariable("rolling_height", "r")
    out = tmp_path / "old.gif"
    assert main(["animate", str(old), "-o", str(out)]) == 0
    new = tmp_path / "new.gif"
    assert main(["animate", str(result), "-o", str(new)]) == 0
    # the same data gives the same pictures
    for a, b in zip(_gif_frames(out), _gif_frames(new)):
        assert np.array_equal(np.asarray(a), np.asarray(b))
