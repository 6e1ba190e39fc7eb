"""Issue 9, outputs, options, environment, server: every user mistake is exit 2, no file is ever lost,
a closed pipe is no error, ``view --serve`` listens on loopback only."""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import FIG1, FIG6, FIG6_SIM, ROOT, CliResult, cli_env, run_cli, run_python

def one_error(p: CliResult, code: int = 2, *needles: str) -> str:
    assert p.code == code, (p.code, p.out[-500:], p.err)
    lines = p.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("powergrasp: error: "), p.err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    return lines[0]


def entries(folder: Path) -> list[str]:
    return sorted(x.name for x in folder.iterdir())


# ----------------------------------------------------------------------------- output paths, up front


@pytest.mark.parametrize(
    "args, option, needle",
    [
        (["view", *FIG6, "--png", "{d}/NAME"], "--png", "must be a .png file"),
        (["view", *FIG6, "--png", "{d}/out.txt"], "--png", "must be a .png file"),
        (["view", *FIG6, "--html", "{d}/out.png"], "--html", "must be a .html or .htm file"),
        (["simulate", FIG6[0], FIG6_SIM, "--plot", "{d}/plot"], "--plot", "must be a .png file"),
        (["view", *FIG6, "--html", "{d}/x.html", "--png", "{d}/x.html"], "--png", "same file as --html"),
        (["simulate", FIG6[0], FIG6_SIM, "--csv", "{d}/X", "--plot", "{d}/X"], "--plot", "same file as --csv"),
        (["simulate", FIG6[0], FIG6_SIM, "--csv", "{d}/X.png", "--plot", "{d}/sub/../X.png"], "--plot", "same file as --csv"),
        (["view", *FIG6, "--html", "{d}/newdir/"], "--html", "ends with a path separator"),
        (["view", *FIG6, "--html", "{d}/newdir/a.html"], "--html", "does not exist"),
        (["view", *FIG6, "--html", "{d}/dangling.html"], "--html", "symbolic link to a missing file"),
        (["view", *FIG6, "--html", "/proc/self/x.html"], "--html", "under /proc"),
        (["view", *FIG6, "--png", "/sys/x.png"], "--png", "under /sys"),
        (["view", *FIG6, "--html", ""], "--html", "is empty"),
        (["contacts", FIG6[0], "--object", "sphere", "--size", "0.1", "-o", "{d}/c.txt"], "-o", "must be a .yaml or .yml"),
        (["contacts", FIG6[0], "--object", "sphere", "--size", "0.1", "-o", "{d}/"], "-o", "ends with a path separator"),
    ],
)
def test_bad_output_paths_are_refused_up_front(tmp_path, args, option, needle):
    (tmp_path / "sub").mkdir()
    (tmp_path / "dangling.html").symlink_to(tmp_path / "nowhere" / "x.html")
    before = entries(tmp_path)
    t0 = time.perf_counter()
    p = run_cli(*[str(a).replace("{d}", str(tmp_path)) for a in args])
    one_error(p, 2, option, needle)
    assert entries(tmp_path) == before  # nothing written, not even NAME.png
    assert p.out == ""  # refused before any work (no "wrote")
    assert time.perf_counter() - t0 < 60


def test_existing_non_regular_file_is_not_replaced_even_with_overwrite(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)
    one_error(run_cli("simulate", FIG6[0], FIG6_SIM, "--csv", fifo, "--overwrite"), 2, "--csv", "not a regular file")


def test_unwritable_folder_is_exit_2(tmp_path):
    if os.geteuid() == 0:
        pytest.skip("root may write everywhere")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        one_error(run_cli("view", *FIG6, "--html", ro / "x.html"), 2, "--html", "not writable")
    finally:
        ro.chmod(0o700)


# ----------------------------------------------------------------------------- atomic, exclusive writing


def test_check_output_library_cases(tmp_path):
    from powergrasp.errors import InputError
    from powergrasp.output import OutputExistsError, check_output, check_outputs

    f = tmp_path / "a.png"
    f.write_bytes(b"mine")
    with pytest.raises(OutputExistsError) as e:
        check_output(f, "--png", False, ".png")
    assert isinstance(e.value, FileExistsError) and e.value.exit_code == 2 and e.value.field == "--png"
    assert check_output(f, "--png", True, ".png") == f
    assert check_output(tmp_path / "B.PNG", "--png", False, ".png") is not None  # extensions: any case
    link = tmp_path / "l.png"
    link.symlink_to(f)
    with pytest.raises(InputError, match="same file as --a"):
        check_outputs([(f, "--a", None), (link, "--b", None)], overwrite=True)
    with pytest.raises(InputError, match="is a folder"):
        check_output(tmp_path, "-o", True)


def test_save_html_and_plot_grasp_never_replace(fig6_loaded, tmp_path):
    from powergrasp.plot import plot_grasp
    from powergrasp.scene import build_scene

    sc = build_scene(fig6_loaded)
    page = tmp_path / "s.html"
    page.write_text("keep me")
    with pytest.raises(FileExistsError):
        sc.save_html(page)
    assert page.read_text() == "keep me"
    size = sc.save_html(page, overwrite=True)
    assert page.stat().st_size == size > 1000
    png = tmp_path / "p.png"
    png.write_bytes(b"keep")
    with pytest.raises(FileExistsError):
        plot_grasp(fig6_loaded, png, links=False)
    assert png.read_bytes() == b"keep"
    svg = tmp_path / "p.svg"
    plot_grasp(fig6_loaded, svg, links=False)
    assert svg.read_text().lstrip().startswith("<?xml")
    assert entries(tmp_path) == ["p.png", "p.svg", "s.html"]  # no temporary file left


def test_file_appearing_while_writing_is_never_replaced(tmp_path, monkeypatch, cli):
    """Another program creates the output path while the command runs: it is kept, the command says so."""
    import powergrasp.output as output

    target = tmp_path / "h.csv"
    real_fsync = os.fsync

    def intruder(fd):
        target.write_text("the other program's data")
        return real_fsync(fd)

    monkeypatch.setattr(output.os, "fsync", intruder)
    r = cli("simulate", FIG6[0], FIG6_SIM, "--csv", target)
    assert r.code == 2 and "--csv" in r.err and "appeared while the command ran" in r.err
    assert target.read_text() == "the other program's data"
    assert entries(tmp_path) == ["h.csv"]


def test_exclusive_create_without_hard_links(tmp_path, monkeypatch):
    """File systems without hard links: an O_EXCL create, still never replacing a file."""
    import powergrasp.output as output

    def no_link(src, dst):
        raise OSError(errno.EPERM, "Operation not permitted")

    monkeypatch.setattr(output.os, "link", no_link)
    f = tmp_path / "x.txt"
    assert output.write_output(f, "hello") == 5 and f.read_text() == "hello"
    with pytest.raises(output.OutputExistsError):
        output.write_output(f, "again")
    assert f.read_text() == "hello" and entries(tmp_path) == ["x.txt"]
    output.write_output(f, "again", overwrite=True)
    assert f.read_text() == "again"


@pytest.mark.parametrize("err", [errno.ENOSPC, errno.EROFS, errno.EACCES])
def test_write_failure_is_exit_2_and_leaves_nothing(tmp_path, monkeypatch, cli, err):
    import powergrasp.output as output

    def fail(fd):
        raise OSError(err, os.strerror(err))

    monkeypatch.setattr(output.os, "fsync", fail)
    r = cli("view", *FIG6, "--html", tmp_path / "x.html")
    assert r.code == 2 and "--html" in r.err and os.strerror(err) in r.err
    assert len(r.err.strip().splitlines()) == 1
    assert entries(tmp_path) == []


@pytest.mark.parametrize("args", [["simulate", FIG6[0], FIG6_SIM, "--csv", "{d}/h.csv"],
                                  ["simulate", FIG6[0], FIG6_SIM, "--plot", "{d}/h.png"],
                                  ["view", *FIG6, "--png", "{d}/v.png"]])
def test_ctrl_c_while_writing_is_130_and_leaves_nothing(tmp_path, monkeypatch, cli, args):
    import powergrasp.output as output

    def interrupt(fd):
        raise KeyboardInterrupt

    monkeypatch.setattr(output.os, "fsync", interrupt)
    r = cli(*[str(a).replace("{d}", str(tmp_path)) for a in args])
    assert r.code == 130 and r.err.strip().splitlines()[-1] == "powergrasp: interrupted"
    assert entries(tmp_path) == []


def test_contacts_output_is_written_exclusively(tmp_path, cli):
    out = tmp_path / "c.yaml"
    args = ("contacts", ROOT / "tests" / "data" / "pushers.urdf", "--object", "box", "--size", "0.1 0.1 0.1", "-o", out)
    out.write_text("mine")
    r = cli(*args)
    assert r.code == 2 and "-o" in r.err and "--overwrite" in r.err and out.read_text() == "mine"


# ----------------------------------------------------------------------------- names are free text


def test_dollar_in_names_draws(tmp_path):
    """Contact and joint names with '$' (matplotlib mathtext) in the view PNG and the simulate plot."""
    import re

    urdf = tmp_path / "h.urdf"
    urdf.write_text(re.sub(r"\bjoint(\d)", r"j$$joint\1", FIG6[0].read_text()))
    text = re.sub(r"\bjoint(\d)", r"j$$joint\1", FIG6_SIM.read_text())
    text = re.sub(r"name: c(\d)", r"name: c$$\1", text)
    cfile = tmp_path / "c.yaml"
    cfile.write_text(text)
    p = run_cli("view", urdf, cfile, "--solve", "--png", tmp_path / "v.png")
    assert p.code == 0, p.err
    p = run_cli("simulate", urdf, cfile, "--plot", tmp_path / "s.png", "--duration", "0.05")
    assert p.code in (0, 3), p.err
    assert (tmp_path / "v.png").read_bytes()[:4] == b"\x89PNG" and (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


# ----------------------------------------------------------------------------- pipes


@pytest.mark.parametrize("args", [["models"], ["models", "--json"], ["analyze", *FIG1], ["optimize", *FIG6],
                                  ["analyze", *FIG6, "--json"]])
def test_closed_pipe_is_exit_0_without_message(args):
    p = subprocess.Popen([sys.executable, "-m", "powergrasp_cli", *map(str, args)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, env=cli_env(), cwd=ROOT)
    p.stdout.close()  # the reader went away before the first byte (`| head -c0`)
    err = p.stderr.read().decode()
    assert p.wait(timeout=120) == 0 and err == "", err


def test_head_on_a_real_pipe():
    cmd = f"{sys.executable} -m powergrasp_cli analyze {FIG1[0]} {FIG1[1]} | head -c1"
    p = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True, env=cli_env(), cwd=ROOT,
                       timeout=120)
    assert p.returncode == 0 and p.stderr == "", p.stderr


# ----------------------------------------------------------------------------- options


FLOAT_OPTIONS = [
    (["simulate", FIG6[0], FIG6_SIM], "--zeta"),
    (["simulate", FIG6[0], FIG6_SIM], "--dt"),
    (["simulate", FIG6[0], FIG6_SIM], "--duration"),
    (["simulate", FIG6[0], FIG6_SIM], "--delay"),
    (["view", *FIG6, "--html", "{d}/x.html"], "--force-scale"),
    (["view", *FIG6, "--html", "{d}/x.html"], "--cone-height"),
    (["optimize", *FIG6], "--tol"),
    (["analyze", *FIG6], "--tol"),
    (["contacts", FIG6[0], "--object", "sphere", "--size", "0.1", "-o", "{d}/c.yaml"], "--tol"),
]


@pytest.mark.parametrize("value", ["inf", "nan", "-inf"])
@pytest.mark.parametrize("base, option", FLOAT_OPTIONS)
def test_non_finite_float_options_are_exit_2(tmp_path, cli, base, option, value):
    r = cli(*[str(a).replace("{d}", str(tmp_path)) for a in base], f"{option}={value}")
    assert r.code == 2 and option in r.err and "finite" in r.err, r.err
    assert len(r.err.strip().splitlines()) == 1


def test_every_float_option_is_checked():
    """Each float option of every command has the shared finite-number callback."""
    import inspect

    import typer

    from powergrasp_cli.commands import analyze, contacts, optimize, simulate, view
    from powergrasp_cli.commands._args import finite

    for fn in (analyze.analyze_cmd, contacts.contacts_cmd, optimize.optimize_cmd, simulate.simulate_cmd, view.view_cmd):
        for name, prm in inspect.signature(fn).parameters.items():
            if prm.annotation in (float, "float") and isinstance(prm.default, typer.models.OptionInfo):
                assert prm.default.callback is finite, f"{fn.__name__}: {name}"


@pytest.mark.parametrize("value", ["inf,0,0", "nan,1,1", "0,0,0", "1e308,1e308,1e308x"])
def test_view_dir_is_checked(tmp_path, cli, value):
    r = cli("view", *FIG6, "--html", tmp_path / "x.html", f"--view-dir={value}")
    assert r.code == 2 and "--view-dir" in r.err and not (tmp_path / "x.html").exists()


def test_huge_view_dir_is_scaled(tmp_path, cli):
    r = cli("view", *FIG6, "--html", tmp_path / "x.html", "--view-dir=1e308,-1e308,1e308")
    assert r.code == 0, r.err


def test_no_arguments_prints_the_help():
    p = run_cli()
    assert p.code == 0 and "Usage" in p.out and "error" not in p.err


# ----------------------------------------------------------------------------- environment


def test_empty_backend_variable_means_unset():
    code = ("import os, sys\nfrom powergrasp_cli.main import main\n"
            "try:\n    main(['optimize', sys.argv[1], sys.argv[2], '--json'])\nexcept SystemExit:\n    pass\n"
            "print('numba' in sys.modules, repr(os.environ['POWERGRASP_BACKEND']), file=sys.stderr)\n")
    for value in ("", "  "):
        p = run_python(code, *FIG6, env=cli_env(POWERGRASP_BACKEND=value), timeout=120)
        assert p.err.strip().splitlines()[-1] == "False 'numpy'", p.err


@pytest.mark.parametrize("value", ["fortran", "numpy\n\x1b[31mfake", "x" * 500])
def test_bad_backend_variable_is_exit_2(value):
    line = one_error(run_cli("analyze", *FIG1, env=cli_env(POWERGRASP_BACKEND=value)), 2, "POWERGRASP_BACKEND",
                     "auto, numba or numpy")
    assert len(line) < 300 and "\x1b" not in line


NUMBA_CHECK = """
import os, sys
import numpy as np
from powergrasp import backend
k = backend.kernels("numba")
k.particular(np.zeros(6), np.zeros((2, 3, 6)), np.ones((2, 3)))
import numba.core.config as cfg
print(cfg.CACHE_DIR)
"""


def test_numba_cache_is_never_written_in_the_package(tmp_path):
    pkg = ROOT / "src" / "powergrasp"
    for f in pkg.rglob("*.nb[ic]"):
        f.unlink()
    env = cli_env(XDG_CACHE_HOME=str(tmp_path / "cache"), NUMBA_CACHE_DIR=None)
    p = run_python(NUMBA_CHECK, env=env, timeout=300)
    assert p.code == 0, p.err
    assert p.out.strip() == str(tmp_path / "cache" / "powergrasp" / "numba")
    assert list((tmp_path / "cache").rglob("*.nbi")), "the compiled kernel is cached in the per-user folder"
    assert not list(pkg.rglob("*.nb[ic]"))
    # a user's NUMBA_CACHE_DIR wins
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    p = run_python(NUMBA_CHECK, env=env, timeout=300)
    assert p.code == 0 and p.out.strip() == str(tmp_path / "mine"), p.err
    assert not list(pkg.rglob("*.nb[ic]"))


# ----------------------------------------------------------------------------- warnings


def test_warnings_are_one_escaped_line():
    import contextlib
    import io

    from powergrasp_cli.common import warn

    buf = io.StringIO()
    with contextlib.redirect_stderr(buf):
        warn("mesh 'a\nb\x1b[2J' is missing")
    assert buf.getvalue() == "powergrasp: warning: mesh 'a\\nb\\x1b[2J' is missing\n"


def test_no_raw_warning_prints_left():
    """All warnings go through common.warn (one helper, escaped)."""
    for f in (ROOT / "cli" / "powergrasp_cli").rglob("*.py"):
        assert "warning: {" not in f.read_text() or f.name == "common.py", f


# ----------------------------------------------------------------------------- server


def _family(pid: int) -> list[int]:
    """``pid`` and its descendants."""
    out, todo = [], [pid]
    while todo:
        q = todo.pop()
        out.append(q)
        for task in Path(f"/proc/{q}/task").glob("*"):
            try:
                todo += [int(x) for x in (task / "children").read_text().split()]
            except OSError:
                pass
    return out


def _socket_inodes(pid: int) -> set[str]:
    inodes = set()
    for q in _family(pid):
        for fd in Path(f"/proc/{q}/fd").iterdir():
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith("socket:["):
                inodes.add(target[8:-1])
    return inodes


def _listeners(inodes: set[str]) -> list[tuple[str, int]]:
    """(address, port) of the LISTEN sockets among ``inodes``, from /proc/net/tcp and tcp6."""
    import ipaddress

    found = []
    for name, v6 in (("tcp", False), ("tcp6", True)):
        try:
            rows = Path(f"/proc/net/{name}").read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            cols = row.split()
            local, state, inode = cols[1], cols[3], cols[9]
            if state != "0A" or inode not in inodes:  # 0A = LISTEN
                continue
            hexaddr, hexport = local.split(":")
            raw = bytes.fromhex(hexaddr)
            if v6:  # four little-endian 32-bit words
                raw = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
                addr = str(ipaddress.IPv6Address(raw))
            else:
                addr = str(ipaddress.IPv4Address(raw[::-1]))
            found.append((addr, int(hexport, 16)))
    return found


def _start_serve(*extra: str) -> tuple[subprocess.Popen, str]:
    p = subprocess.Popen([sys.executable, "-m", "powergrasp_cli", "view", *map(str, FIG1), "--serve", *extra],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=cli_env(), cwd=ROOT)
    seen = ""
    deadline = time.time() + 120
    while time.time() < deadline:
        line = p.stdout.readline()
        if not line:
            break
        seen += line
        if "listening at" in line:
            return p, line
    p.kill()
    raise AssertionError(f"no listening line: {seen!r} {p.stderr.read()!r}")


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="needs Linux /proc")
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_serve_listens_on_loopback_only(sig):
    from powergrasp_cli.live import is_loopback

    p, line = _start_serve("--port", "0")
    family = _family(p.pid)
    try:
        listen = _listeners(_socket_inodes(p.pid))
        assert listen, "the web server listens"
        assert all(is_loopback(a) for a, _ in listen), listen
        port = next(port for a, port in listen if f":{port}/" in line)
        assert f"http://127.0.0.1:{port}/static/" in line and "this machine only" in line
        import urllib.request

        with urllib.request.urlopen(f"http://127.0.0.1:{port}/static/", timeout=10) as r:
            assert b"meshcat" in r.read().lower()
    finally:
        p.send_signal(sig)
        try:
            assert p.wait(timeout=30) == 0
        finally:
            if p.poll() is None:
                p.kill()
    assert "stopped" in p.stdout.read()
    time.sleep(0.5)
    alive = [q for q in family if Path(f"/proc/{q}").exists() and "zombie" not in Path(f"/proc/{q}/status").read_text()]
    assert not alive, alive


def test_serve_options(tmp_path):
    one_error(run_cli("view", *FIG1, "--html", tmp_path / "x.html", "--port", "7000"), 2, "--port", "only with --serve")
    one_error(run_cli("view", *FIG1, "--html", tmp_path / "x.html", "--host", "0.0.0.0"), 2, "--host", "only with --serve")
    one_error(run_cli("view", *FIG1, "--serve", "--port", "70000"), 2, "--port", "0..65535")
    one_error(run_cli("view", *FIG1, "--serve", "--host", "no-such-host.invalid"), 2, "--host", "cannot resolve")
    one_error(run_cli("view", *FIG1, "--serve", "--host", "192.0.2.1"), 2, "--host", "not an address of this machine")


def test_serve_port_in_use_is_exit_2():
    import socket

    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    s.listen(1)
    try:
        one_error(run_cli("view", *FIG1, "--serve", "--port", str(s.getsockname()[1])), 2, "--port", "in use")
    finally:
        s.close()
