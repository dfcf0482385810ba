"""The `trisphere` command: help works, bad input ends in one line and a non-zero exit."""

from __future__ import annotations

import errno
import math
import os
import socket
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from app import cli
from app.cli import options, parser
from app.web import addresses
from tests.support.paths import ROOT

A_FILE = "a-file.txt"
"""A regular file in the working folder of every bad command, for --out and --traces."""


def trisphere(
    *args: str, timeout: float = 60, cwd: Path | None = None
) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "app.cli", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
        env=env,
    )


def test_help_lists_the_commands():
    out = trisphere("--help")
    assert out.returncode == 0
    for command in ("serve", "run"):
        assert command in out.stdout


def test_experiment_names_in_help_match_the_experiments():
    import experiments

    assert options.EXPERIMENTS == experiments.EXPERIMENTS
    assert options.WHEELS == experiments.WHEELS and options.MECHANICS == experiments.MECHANICS


def test_run_options_parse_to_what_the_experiments_take():
    parse = parser.build_parser().parse_args
    args = parse(["run", "corner", "--out", "x", "--wheels", "both", "--mechanics", "paper"])
    assert args.wheels == ("friction", "rollers") and args.mechanics == "paper"
    args = parse(["run", "avoidance", "--out", "x", "--wheels", "rollers", "--tuning-trials", "3"])
    assert args.wheels == ("rollers",) and args.tuning_trials == 3
    assert parse(["serve"]).seed == 0 and parse(["serve", "--seed", "7"]).seed == 7
    args = parse(["run", "all", "--out", "x"])
    assert args.wheels is None and args.mechanics == "lab" and args.tuning_trials is None


BAD_INPUT = [
    (("--bogus",), 2, "--bogus"),
    (("serve", "--port", "99999"), 2, "port must be in 0..65535"),
    (("serve", "--port", "eighty"), 2, "not a port number"),
    (("serve", "--arena", "moon"), 2, "unknown arena 'moon'"),
    (("serve", "--wheels", "tracks"), 2, "unknown wheel model 'tracks'"),
    (("serve", "--seed", "-1"), 2, "must be in 0..4294967295"),
    (("serve", "--seed", "one"), 2, "not an integer"),
    (("run", "fig9", "--out", "x"), 2, "unknown experiment 'fig9'"),
    (("run", "fig3", "--out", "x", "--jobs", "0"), 2, "must be >= 1"),
    (("run", "corner", "--out", "x", "--angles", "90,abc"), 2, "comma-separated"),
    (("run", "fig3"), 2, "--out"),
    # An address viser cannot bind, or a name that does not resolve, used to hang the server.
    # Either of our resolver's refusals (no such name, or no answer within the bound) names it.
    (("serve", "--host", "evil.invalid", "--port", "0"), 2, "host 'evil.invalid'"),
    (("serve", "--host", "10.255.255.1", "--port", "0"), 2, "cannot listen on 10.255.255.1"),
    (("serve", "--host", ""), 2, "empty host would listen on every interface"),
    # Used to end in an IndexError traceback deep in fig3 (segments without a single sample).
    (("run", "fig3", "--out", "x", "--seconds-scale", "1e-300"), 2, "must be in 0.01..100"),
    (("run", "fig3", "--out", "x", "--seconds-scale", "nan"), 2, "must be in 0.01..100"),
    (("run", "fig3", "--out", ""), 2, "empty folder name would write into the current folder"),
    (("run", "fig3", "--out", A_FILE), 2, f"'{A_FILE}' exists and is not a folder"),
    (("run", "corner", "--out", "x", "--wheels", "tracks"), 2, "unknown wheel model 'tracks'"),
    (("run", "corner", "--out", "x", "--wheels", "rollers,rollers"), 2, "wheel models repeat"),
    (("run", "fig4c", "--out", "x", "--mechanics", "yars"), 2, "unknown mechanics 'yars'"),
    (("run", "corner", "--out", "x", "--tuning-trials", "0"), 2, "must be in 1..10000"),
]
"""Bad input run as the real command: one line on stderr, no traceback, nothing written."""

JOBS = ("run", "fig3", "--out", "out", "--jobs", "999", "--seconds-scale", "0.01", "--quiet")


@pytest.fixture(scope="module")
def command_runs(tmp_path_factory) -> dict[tuple[str, ...], tuple]:
    """Every command of :data:`BAD_INPUT` and :data:`JOBS`, one per core at a time (each start
    costs a second of imports), each in a folder of its own holding :data:`A_FILE`. Maps the
    arguments to ``(completed process, seconds until it ended, its folder)``."""
    base = tmp_path_factory.mktemp("cli")

    def one(i: int, args: tuple[str, ...]) -> tuple:
        cwd = base / f"case{i}"
        cwd.mkdir()
        (cwd / A_FILE).write_text("not a folder")
        start = time.monotonic()
        out = trisphere(*args, cwd=cwd)
        return out, time.monotonic() - start, cwd

    cases = [JOBS] + [args for args, _, _ in BAD_INPUT]
    with ThreadPoolExecutor(max_workers=options.available_cores()) as pool:
        results = list(pool.map(one, range(len(cases)), cases))
    return dict(zip(cases, results, strict=True))


@pytest.mark.parametrize(("args", "status", "message"), BAD_INPUT)
def test_bad_input_is_one_line_and_non_zero(command_runs, args, status, message):
    out, seconds, cwd = command_runs[args]
    assert out.returncode == status, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith(("trisphere: error: ", f"trisphere {args[0]}: error: "))
    assert message in lines[0]
    assert "Traceback" not in out.stderr + out.stdout
    assert sorted(p.name for p in cwd.iterdir()) == [A_FILE]  # nothing written


@pytest.mark.timing
@pytest.mark.parametrize("args", [args for args, _, _ in BAD_INPUT if "--host" in args])
def test_bad_hosts_are_refused_before_the_server_starts(command_runs, args):
    """Coarse wall-clock bound: a host that cannot be served is refused within seconds (the
    server never starts, the resolver is given up on)."""
    _, seconds, _ = command_runs[args]
    assert seconds < 10


HOSTILE = [
    (("serve", "--host", "  "), 2, "empty host"),
    (("serve", "--host", "\t"), 2, "empty host"),
    (("serve", "--host", "evil.invalid"), 2, "host 'evil.invalid'"),
    (("serve", "--host", "10.255.255.1"), 2, "cannot listen on 10.255.255.1: "),
    (("serve", "--host", "127.0.0.1:8080"), 2, "host '127.0.0.1:8080'"),
    (("serve", "--host", "x" * 5000), 2, "not a valid host name: 'xxxxxxxxxx"),
    (("serve", "--port", ""), 2, "not a port number"),
    (("serve", "--port", "-1"), 2, "port must be in 0..65535"),
    (("serve", "--port", "nan"), 2, "not a port number"),
    (("serve", "--port", "9" * 5000), 2, "not a port number"),
    (("serve", "--arena", ""), 2, "unknown arena ''"),
    (("serve", "--wheels", " "), 2, "unknown wheel model ' '"),
    (("serve", "--allow-host", "proxy.example:443"), 2, "give the name without a port"),
    (("serve", "--allow-host", "*.example"), 2, "not a host name"),
    (("serve", "--allow-host", ""), 2, "not a host name"),
    (("serve", "--allow-host", "http://proxy.example"), 2, "not a host name"),
    (("replay", "x.parquet", "--allow-host", "a b"), 2, "not a host name"),
    (("replay", "x", "--host", "0.0.0.0", "--port", "0", "--no-token"), 2, "--no-token is allowed"),
    (("replay", "x.parquet", "--max-connections", "0"), 2, "must be in 1..1000"),
    (("sweep", "corner", "--out", "x", "--keep-traces", "0"), 2, "--keep-traces must be >= 1"),
    (("sweep", "avoidance", "--out", "x", "--keep-traces", "2"), 2, "only a corner sweep"),
    (("sweep", "corner", "--out", "x", "--weight", "H1>H1=1,1"), 2, "--weight H1>H1: values"),
    (("serve", "--traces", ""), 2, "empty folder name"),
    (("serve", "--traces", " "), 2, "empty folder name"),
    (("serve", "--traces", A_FILE), 2, "exists and is not a folder"),
    (("run", "", "--out", "x"), 2, "unknown experiment ''"),
    (("run", "fig3", "--out", " "), 2, "empty folder name"),
    (("run", "fig3", "--out", "\t\n"), 2, "empty folder name"),
    (("run", "fig3", "--out", "/dev/null"), 2, "exists and is not a folder"),
    (("run", "fig3", "--out", "x", "--jobs", ""), 2, "not an integer"),
    (("run", "fig3", "--out", "x", "--jobs", "-3"), 2, "must be >= 1"),
    (("run", "fig3", "--out", "x", "--jobs", "inf"), 2, "not an integer"),
    (("run", "fig3", "--out", "x", "--jobs", "1.5"), 2, "not an integer"),
    (("run", "corner", "--out", "x", "--trials", "0"), 2, "must be in 1..10000"),
    (("run", "corner", "--out", "x", "--trials", "nan"), 2, "not an integer"),
    (("run", "corner", "--out", "x", "--trials", "1000000000"), 2, "must be in 1..10000"),
    (("run", "corner", "--out", "x", "--trials", "9" * 5000), 2, "not an integer"),
    (("run", "corner", "--out", "x", "--angles", ""), 2, "comma-separated"),
    (("run", "corner", "--out", "x", "--angles", "nan"), 2, "must lie in 10..170"),
    (("run", "corner", "--out", "x", "--angles", "90,inf"), 2, "must lie in 10..170"),
    (("run", "corner", "--out", "x", "--angles", "90,-90"), 2, "must lie in 10..170"),
    (("run", "corner", "--out", "x", "--angles", "90,90"), 2, "corner angles repeat"),
    (("run", "corner", "--out", "x", "--angles", ",".join(["90"] * 13)), 2, "at most 12"),
    (("run", "fig3", "--out", "x", "--seconds-scale", ""), 2, "not a number"),
    (("run", "fig3", "--out", "x", "--seconds-scale", "inf"), 2, "must be in 0.01..100"),
    (("run", "fig3", "--out", "x", "--seconds-scale=-inf"), 2, "must be in 0.01..100"),
    (("run", "fig3", "--out", "x", "--seconds-scale", "-1"), 2, "must be in 0.01..100"),
    (("run", "fig3", "--out", "x", "--seconds-scale", "0"), 2, "must be in 0.01..100"),
    (("run", "fig3", "--out", "x", "--seconds-scale", "1e300"), 2, "must be in 0.01..100"),
    (("run", "fig3", "--out", "x", "--seconds-scale", "fast"), 2, "not a number: 'fast'"),
    (("bench", "--seconds", ""), 2, "not a number"),
    (("bench", "--seconds", "nan"), 2, "must be in 1..3600"),
    (("bench", "--seconds", "-1"), 2, "must be in 1..3600"),
    (("bench", "--seconds", "1e300"), 2, "must be in 1..3600"),
    (("bench", "--lab-seconds", "inf"), 2, "must be in 1..3600"),
    (("bench", "--lab-seconds", "0"), 2, "must be in 1..3600"),
    (("bench", "--lab-seconds", "soon"), 2, "not a number"),
]
"""Hostile values for every flag, through :func:`cli.main` in this process (the command's
whole program, without the second of imports per run)."""


@pytest.mark.parametrize(("args", "status", "message"), HOSTILE)
def test_hostile_values_end_in_one_line(tmp_path, monkeypatch, capsys, args, status, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / A_FILE).write_text("not a folder")
    try:
        code = cli.main(list(args))
    except SystemExit as exit_:  # argparse's own errors
        code = exit_.code
    err = capsys.readouterr().err
    assert code == status, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert message in lines[0]
    assert len(lines[0]) < 300
    assert sorted(p.name for p in tmp_path.iterdir()) == [A_FILE]


def test_jobs_above_the_core_count_are_capped_with_a_note(command_runs):
    out, _, cwd = command_runs[JOBS]
    assert out.returncode == 0, out.stderr
    cores = options.available_cores()
    lines = out.stderr.strip().splitlines()
    assert lines == [
        f"trisphere: note: --jobs 999 is more than the {cores} core(s) here; using {cores}"
    ]
    summary = (cwd / "out" / "summary.md").read_text()
    assert "--seconds-scale 0.01" in summary  # the smallest scale still runs to a summary
    assert f"{cores} job(s) on {cores} core(s)" in summary


def test_jobs_beyond_the_cores_are_capped_to_them_with_a_note():
    """More workers than cores run as many as there are cores, with a note naming the number
    asked for."""
    assert options.cap_jobs(3, 4) == (3, None)
    assert options.cap_jobs(4, 4) == (4, None)
    jobs, note = options.cap_jobs(999, 4)
    assert jobs == 4 and note is not None and "999" in note


def parse_run(*args: str):
    return parser.build_parser().parse_args(["run", "fig3", "--out", "x", *args])


@pytest.mark.parametrize("scale", ["0.01", "1", "100"])
def test_seconds_scale_range_is_inclusive(scale):
    assert parse_run("--seconds-scale", scale).seconds_scale == float(scale)


@pytest.mark.parametrize("scale", ["0.0099", "100.01"])
def test_seconds_scale_just_outside_the_range_is_refused(scale, capsys):
    with pytest.raises(SystemExit) as exit_:
        parse_run("--seconds-scale", scale)
    assert exit_.value.code == 2
    assert "must be in 0.01..100" in capsys.readouterr().err


def test_cli_limits_match_the_experiments():
    from experiments import SECONDS_SCALE_RANGE

    assert options.SECONDS_SCALE_RANGE == SECONDS_SCALE_RANGE


def experiment_runners():
    import experiments
    from experiments import ablation, corner, fig3, fig4

    return {
        "run": lambda s: experiments.run("fig3", seconds_scale=s, progress=False),
        "fig3": lambda s: fig3.run(s, progress=False),
        "fig4a": fig4.run_a,
        "fig4b": fig4.run_b,
        "fig4c": fig4.run_c,
        "corner": lambda s: corner.run(trials=1, seconds_scale=s, progress=False),
        "ablation": lambda s: ablation.run(trials=1, seconds_scale=s, progress=False),
    }


@pytest.mark.parametrize("name", list(experiment_runners()))
@pytest.mark.parametrize("scale", [1e-300, 0.0, -1.0, math.nan, math.inf, 1e300, "fast"])
def test_experiments_refuse_a_seconds_scale_out_of_range(name, scale):
    with pytest.raises(ValueError, match=r"seconds_scale must be (in 0\.01\.\.100|a number)"):
        experiment_runners()[name](scale)


def test_loopback_detection():
    is_loopback = addresses.is_loopback
    assert is_loopback("127.0.0.1") and is_loopback("localhost")
    assert is_loopback("::1")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.2")
    assert is_loopback("127.5.6.7") and is_loopback("[::1]") and is_loopback("::ffff:127.0.0.1")
    assert not is_loopback("::") and not is_loopback("") and not is_loopback("example.com")


def test_localhost_binds_a_loopback_address():
    address = addresses.bind_address("localhost")
    assert addresses.is_loopback(address)
    assert addresses.bind_address(" 127.0.0.1 ") == "127.0.0.1"
    assert addresses.bind_address("0.0.0.0") == "0.0.0.0"


def ipv6_loopback() -> bool:
    try:
        with socket.socket(socket.AF_INET6) as s:
            s.bind(("::1", 0))
    except OSError:
        return False
    return True


@pytest.mark.skipif(not ipv6_loopback(), reason="no IPv6 loopback on this machine")
def test_ipv6_literals_bind():
    assert addresses.bind_address("::1") == "::1"
    assert addresses.bind_address("[::1]") == "::1"


@pytest.mark.parametrize(
    ("host", "message"),
    [
        ("", "empty host"),
        (" \t", "empty host"),
        ("evil.invalid", r"host 'evil\.invalid'"),
        ("10.255.255.1", r"^cannot listen on 10\.255\.255\.1: "),
        ("127.0.0.1:8080", r"host '127\.0\.0\.1:8080'"),
        ("a" * 300, "^not a valid host name: 'aaaa.*longer than 253 characters"),
        ("a" * 64 + ".example", "^not a valid host name: 'aaaa.*longer than 63 characters"),
    ],
)
def test_hosts_that_cannot_be_served_are_refused(host, message):
    with pytest.raises(addresses.AddressError, match=message) as error:
        addresses.bind_address(host)
    assert "\n" not in str(error.value)


def test_a_resolver_that_hangs_is_given_up_on(monkeypatch):
    release = threading.Event()

    def hanging(*_args, **_kwargs):
        release.wait(30)
        raise socket.gaierror(socket.EAI_AGAIN, "Temporary failure in name resolution")

    monkeypatch.setattr(socket, "getaddrinfo", hanging)
    try:
        with pytest.raises(addresses.AddressError, match="did not resolve within 0.3 s"):
            addresses.bind_address("slow.example", timeout=0.3)
    finally:
        release.set()


def test_a_name_the_resolver_refuses_is_named_in_our_words(monkeypatch):
    def no_such_name(*_args, **_kwargs):
        raise socket.gaierror(socket.EAI_NONAME, "x")

    monkeypatch.setattr(socket, "getaddrinfo", no_such_name)
    with pytest.raises(addresses.AddressError, match=r"^cannot resolve host 'gone\.example': "):
        addresses.bind_address("gone.example")


def test_any_other_resolver_failure_is_one_short_line(monkeypatch):
    """Whatever else the resolver or the idna codec raises, its text is cut to one short line."""

    def odd(*_args, **_kwargs):
        raise UnicodeError("a reason\nover two lines " + "and very long " * 40)

    monkeypatch.setattr(socket, "getaddrinfo", odd)
    with pytest.raises(
        addresses.AddressError, match=r"^not a valid host name: 'odd\.example' "
    ) as error:
        addresses.bind_address("odd.example")
    assert "\n" not in str(error.value) and len(str(error.value)) < 150


def test_an_address_no_interface_has_is_said_so(monkeypatch):
    monkeypatch.setattr(addresses, "_bind_error", lambda *_args: OSError(errno.EADDRNOTAVAIL, "x"))
    with pytest.raises(
        addresses.AddressError,
        match=r"^cannot listen on 10\.1\.2\.3: no interface of this machine has that address$",
    ):
        addresses.bind_address("10.1.2.3")


@pytest.mark.parametrize(
    ("args", "prog", "named"),
    [(("--bogus",), "trisphere", "--bogus"), (("run", "fig3"), "trisphere run", "--out")],
)
def test_the_parsers_own_errors_are_our_line_with_a_pointer_to_help(capsys, args, prog, named):
    with pytest.raises(SystemExit) as exit_:
        cli.main(list(args))
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert exit_.value.code == 2
    assert line.startswith(f"{prog}: error: ") and line.endswith(f" (see {prog} --help)")
    assert named in line


@pytest.mark.timing
def test_a_hanging_resolver_is_given_up_on_within_its_timeout(monkeypatch):
    """Coarse wall-clock bound of the resolver timeout (0.3 s asked, 2 s allowed)."""
    release = threading.Event()

    def hanging(*_args, **_kwargs):
        release.wait(30)
        raise socket.gaierror(socket.EAI_AGAIN, "Temporary failure in name resolution")

    monkeypatch.setattr(socket, "getaddrinfo", hanging)
    start = time.monotonic()
    try:
        with pytest.raises(addresses.AddressError):
            addresses.bind_address("slow.example", timeout=0.3)
        assert time.monotonic() - start < 2
    finally:
        release.set()


def test_a_busy_port_is_left_to_the_server_and_a_bad_one_refused():
    with socket.socket() as blocker:
        blocker.bind(("127.0.0.1", 0))
        blocker.listen()
        addresses.check_port("127.0.0.1", blocker.getsockname()[1])  # viser moves on from it
    addresses.check_port("127.0.0.1", 0)
    with pytest.raises(addresses.AddressError, match="0..65535"):
        addresses.check_port("127.0.0.1", 70000)


def test_version_is_the_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    import tomllib

    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    with pytest.raises(SystemExit) as info:
        cli.main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"trisphere {pyproject['project']['version']}"


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_an_existing_summary_is_kept_unless_forced(tmp_path, capsys, command):
    """``run --out DIR`` and ``sweep --out DIR`` once replaced the summary.md already there;
    now that is one line and exit 2 before anything runs (``--force`` replaces it)."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.md").write_text("the user's notes")
    args = {"run": ["run", "fig3", "--seconds-scale", "0.01"],
            "sweep": ["sweep", "corner", "--trials", "1", "--seconds", "0.2", "--angles", "90",
                      "--controller", "braitenberg"]}[command]  # fmt: skip
    try:
        code = cli.main([*args, "--out", str(out), "--quiet"])
    except SystemExit as exit_:
        code = exit_.code
    err = capsys.readouterr().err
    assert code == 2, err
    (line,) = err.strip().splitlines()
    assert "summary.md exists" in line and "--force" in line, line
    assert sorted(p.name for p in out.iterdir()) == ["summary.md"]
    assert (out / "summary.md").read_text() == "the user's notes"
    assert cli.main([*args, "--out", str(out), "--quiet", "--force"]) == 0
    assert (out / "summary.md").read_text() != "the user's notes"
    assert not [p.name for p in out.rglob("*") if p.name.startswith(".")]  # no temporary left
