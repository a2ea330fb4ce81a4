"""Hostile files (issue 14): every file in tests/data/hostile/ (and the big ones tests/hostile.py
builds) gives its one-line ReaderError within a second, in a process whose address space is
capped, so an allocation the checks missed fails the test instead of passing slowly; the
CLI reports each as one line on stderr with exit code 2."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))
import hostile  # noqa: E402
from helpers import data, need  # noqa: E402

HOSTILE = hostile.HERE
ANY = object()
MEMORY = 3 << 30  # bytes of address space for the reading process (NumPy and the libraries need ~1 GB)

# one child reads every file under the cap and reports (name, seconds, ReaderError problem or None)
DRIVER = """
import json, resource, sys, time
resource.setrlimit(resource.RLIMIT_AS, ({memory}, {memory}))
from pointao.importers import ReaderError, read
out = []
for path in sys.argv[1:]:
    t = time.perf_counter()
    try:
        ps = read(path)
        for i in range(1, ps.frame_count):
            ps.load_frame(i)
        problem = None
    except ReaderError as exc:
        problem = exc.problem
    except MemoryError:
        problem = 'MemoryError'
    out.append((path, time.perf_counter() - t, problem))
print(json.dumps(out))
"""


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """(path, expected words or None for 'any one-line error') of every hostile file."""
    files = {HOSTILE / name: words for name, words in hostile.EXPECTED.items()}
    missing = [p.name for p in files if not p.exists()]
    assert not missing, f"run tests/hostile.py: {missing}"
    big = hostile.build_big(tmp_path_factory.mktemp("hostile"))
    files.update({big[name]: words for name, words in hostile.EXPECTED_BIG.items()})
    # inputs the fuzzing benchmark found: read, or a one-line ReaderError (never worse), quickly
    files.update(
        {p: hostile.EXPECTED_FUZZ.get(p.name, ANY) for p in sorted((HOSTILE / "fuzz").glob("*")) if p.is_file()}
    )
    assert all((HOSTILE / "fuzz" / name).exists() for name in hostile.EXPECTED_FUZZ)
    return files


def read_all(paths, env=None):
    r = subprocess.run(
        [sys.executable, "-c", DRIVER.format(memory=MEMORY), *map(str, paths)],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stderr == "", r.stderr[-2000:]  # nothing on stderr: no warnings, no Rust panic text
    return {Path(p): (seconds, problem) for p, seconds, problem in json.loads(r.stdout)}


def test_every_hostile_file_fails_fast_with_its_words(corpus):
    results = read_all(corpus)
    slow, wrong = [], []
    for path, words in corpus.items():
        seconds, problem = results[path]
        if problem is not None and path.name in problem:  # a ReaderError inside another's words
            wrong.append(f"{path.name}: {problem!r} (its name twice)")
        if seconds > 1.0:
            slow.append(f"{path.name}: {seconds:.2f} s")
        if words is ANY:  # and not a library's exception wrapped by importers._unforeseen
            if problem == "MemoryError" or (
                problem is not None and ("\n" in problem or "could not be read as" in problem)
            ):
                wrong.append(f"{path.name}: {problem!r}")
        elif words is None:  # a file that must be read, quickly
            if problem is not None:
                wrong.append(f"{path.name}: {problem}")
        elif problem is None or problem == "MemoryError" or words not in problem or "\n" in problem:
            wrong.append(f"{path.name}: {problem!r}, expected {words!r}")
    assert not wrong, wrong
    assert not slow, slow


@pytest.mark.parametrize("reader", ["pye57", "e57"])
def test_an_e57_page_checksum_is_named_by_both_libraries(reader):
    """A damaged copy's page checksum: libE57Format's 10 lines of debug context and the Rust
    reader's panic text were passed on (cut at 400 characters); both are now one sentence."""
    need(reader)
    path = HOSTILE / "e57_page_checksum.e57"
    seconds, problem = read_all([path], dict(os.environ, POINTAO_E57_READER=reader))[path]
    assert problem == hostile.EXPECTED["e57_page_checksum.e57"]
    assert seconds < 1.0


def test_the_decompression_cap_can_be_lifted(tmp_path):
    """POINTAO_MAX_EXPANSION raises the cap for people who really have such files: the LZF
    bomb (120 MB from 1.4 MB, 86x) is then read, at NumPy speed."""
    big = hostile.build_big(tmp_path)
    env = dict(os.environ, POINTAO_MAX_EXPANSION="100")
    seconds, problem = read_all([big["pcd_lzf_bomb.pcd"]], env)[big["pcd_lzf_bomb.pcd"]]
    assert problem is None
    assert seconds < 6.0  # 120 MB of 264-byte copies: about 200 MB/s on the loaded two-core machine (docs/security.md)


def test_a_truncated_gsd_frame_is_left_out_with_a_note(tmp_path):
    """Issue 13: every GSD frame's chunks are checked when the file is opened; a cut last
    frame is not counted, and the note says why."""
    from pointao.importers import read

    src = data("mdanalysis", "example_longer.gsd")
    raw = src.read_bytes()
    (tmp_path / "cut.gsd").write_bytes(raw[:-100])
    ps = read(tmp_path / "cut.gsd")
    whole = read(src)
    assert ps.frame_count == whole.frame_count - 1
    assert (
        ps.metadata["frames_note"] == f"frame {whole.frame_count} of {whole.frame_count} is incomplete "
        "(truncated) and was left out"
    )
    ps.load_frame(ps.frame_count - 1)  # every counted frame loads


CLI_CASES = [
    "laz_chunk_count.laz",
    "las14_evlr_count.las",
    "las_points.las",
    "e57_record_count.e57",
    "pcd_usize.pcd",
    "bomb.txt.bz2",
    "npy_negative_shape.npy",
    "lammps_negative_atoms.lammpstrj",
]


def test_the_cli_says_one_line(tmp_path):
    """`pointao info` on hostile files, a folder, a FIFO, a missing file and a name with a
    newline, `pointao render` with an output it cannot write and out-of-range numbers: exit
    2, exactly one line on stderr naming the file or the option."""
    fifo = tmp_path / "pipe.las"
    os.mkfifo(fifo)
    (tmp_path / "dir.ply").mkdir()
    odd = tmp_path / "two\nlines.ply"
    odd.write_bytes(b"ply\n")
    cases = [(HOSTILE / n, hostile.EXPECTED[n]) for n in CLI_CASES]
    cases += [
        (fifo, "named pipe"),
        (tmp_path / "dir.ply", "is a folder"),
        (tmp_path / "none.las", "file not found"),
        (odd, "two\\nlines.ply"),
    ]
    runs = [(["info", str(p)], words) for p, words in cases]
    (tmp_path / "afile").write_bytes(b"x")
    demo = ["render", "--demo", "argon", "--demo-size", "100"]
    runs += [
        (demo + ["-o", str(tmp_path / "afile" / "x.png")], "cannot write"),  # a folder that is a file
        (demo + ["--frames", "0-10000000000", "-o", str(tmp_path / "x.png")], "--frames 0-10000000000"),
        (
            ["render", "--demo", "argon", "--demo-size", "99999999999", "-o", str(tmp_path / "x.png")],
            "--demo-size must be",
        ),
    ]
    if Path("/proc/self").is_dir():  # a folder that takes no files, even for root (Blender failed to save)
        runs.append((demo + ["-o", "/proc/x.png"], "cannot write /proc/x.png: the folder takes no new files"))
    exe = Path(sys.executable).parent / "pointao"
    procs = [
        (args, words, subprocess.Popen([str(exe), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
        for args, words in runs
    ]
    for path, words, proc in procs:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 2, (path, out, err)
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith("pointao: ") and words in lines[0], (path, err)
        assert out == ""


def test_an_output_on_a_read_only_mount_says_so(tmp_path, monkeypatch):
    """A folder on a read-only file system: os.access says no there as it does for missing
    permissions, so the probe file's error gives the words (it once said 'permission denied',
    or 'Read-only file system' for a folder to be made)."""
    import errno
    import tempfile

    from pointao.pointao_addon import cli

    def refuse(*args, **kwargs):
        raise OSError(errno.EROFS, "Read-only file system")

    monkeypatch.setattr(os, "access", lambda *args: False)
    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    with pytest.raises(cli.InputError, match=r"^cannot write .*x\.png: read-only file system$"):
        cli.writable(tmp_path / "x.png")
    assert cli.os_words(OSError(errno.EROFS, "Read-only file system")) == "read-only file system"


@pytest.mark.parametrize("how", ["abort", "exit"])
def test_a_reader_process_that_dies_is_one_error(tmp_path, monkeypatch, capfd, how):
    """What the isolation is for: the child reading a LAZ or E57 file aborts (as lazrs and the
    E57 libraries did on hostile files) or ends without a result; the caller gets one
    ReaderError and nothing reaches stderr."""
    from pointao.importers import ReaderError, isolate, read

    need("pye57")
    good = tmp_path / "good.e57"
    hostile.tiny_e57(good)
    assert read(good).count == 10
    if how == "abort":  # the child dies by a signal, as a Rust abort or a C++ segfault would
        monkeypatch.setattr(isolate, "CHILD", "import os\nos.abort()\n")
        words = "the E57 decoder crashed on this file (SIGABRT)"
    else:  # the child ends without a word (killed for its memory, an interpreter error)
        monkeypatch.setattr(isolate, "CHILD", "import sys\nsys.exit(3)\n")
        words = "the E57 decoder stopped on this file (exit code 3)"
    capfd.readouterr()
    with pytest.raises(ReaderError, match=words.replace("(", r"\(").replace(")", r"\)")):
        read(good)
    assert capfd.readouterr().err == ""
