"""bench/bench_mpc.py takes its backends from the registry, not from a list of its own."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from dlonid.control import backends as registry

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
import bench_mpc  # noqa: E402


@pytest.fixture
def extra_backend(monkeypatch: pytest.MonkeyPatch) -> str:
    """A real-time backend registered for the test only (the registry's dict is restored)."""
    registry.backends()  # load the shipped ones first
    monkeypatch.setattr(registry._REGISTRY, "_specs", dict(registry._REGISTRY._specs))
    registry.register_backend(registry.Backend("test_rt", lambda *a: None, real_time=True))
    return "test_rt"


def test_default_backends_are_the_registry_plus_slot_rows(extra_backend: str) -> None:
    names = list(registry.names())
    assert extra_backend in names
    rt = [n for n, b in registry.backends().items() if b.real_time]
    assert bench_mpc.default_backends(2) == [*names, *(f"{n}+s2" for n in rt)]
    assert f"{extra_backend}+s3" in bench_mpc.default_backends(3)
    assert bench_mpc.default_backends(0) == names


def test_unknown_backend_is_refused_with_the_registered_names(extra_backend: str) -> None:
    assert bench_mpc.check_backends(["rti", "rti_hpipm+s2", extra_backend]) is None
    msg = bench_mpc.check_backends(["rti", "nosuch"])
    assert msg is not None and "'nosuch'" in msg and extra_backend in msg
    assert bench_mpc.check_backends(["rti+sx"]) is not None


def test_cli_exits_2_on_an_unknown_backend(capsys: pytest.CaptureFixture[str],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "argv", ["bench_mpc.py", "--backends", "nosuch"])
    with pytest.raises(SystemExit) as exc:
        bench_mpc.main()
    assert exc.value.code == 2
    assert "registered: rti" in capsys.readouterr().err
