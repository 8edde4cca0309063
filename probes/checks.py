"""Generic checks of one command, and the builder of the common probe: set up a sandbox, run
one command, check its exit code, message and writes."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

from probes.harness import FINAL_ARTIFACTS, Probe, Proc, Result, Sandbox, failed, passed

Args = Sequence[str] | Callable[[Sandbox], Sequence[str]]
Setup = Callable[[Sandbox], None] | None


def message_problem(p: Proc, mention: Iterable[str] = ()) -> str | None:
    """For an exit-2 command: None if stderr holds one clear error message (``dlonid:
    error: ...``, or click's ``Error: ...`` for a bad option) naming every ``mention``."""
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    ours = [ln for ln in lines if ln.startswith("dlonid: error:")]
    clicks = [ln for ln in lines if ln.startswith("Error: ")]
    if len(ours) > 1:
        return f"{len(ours)} error messages, expected one"
    if not ours and not clicks:
        return f"no 'dlonid: error:' message: {p.tail()!r}"
    low = p.stderr.lower()
    for m in mention:
        if m.lower() not in low:
            return f"message does not name {m!r}: {p.tail(2)!r}"
    return None


def artifacts_touched(sb: Sandbox) -> list[str]:
    """Final artifacts (metrics, datasets, CSVs, networks, pages) created or changed under
    work/ since the snapshot."""
    changed, gone = sb.changes()
    return [p for p in changed + gone if p.startswith("cwd/work/") and
            FINAL_ARTIFACTS.search(p[len("cwd/work/"):]) and ".tmp-" not in p]


def expect(p: Proc, codes: int | Iterable[int], sb: Sandbox | None = None,
           mention: Iterable[str] = (), keep_artifacts: bool = True) -> Result:
    """The generic verdict: no timeout, no traceback, an expected exit code, for exit 2 one
    clear message naming ``mention``; nothing written outside the allowed dirs; and, when the
    command failed, no final artifact made or changed (``keep_artifacts``)."""
    codes = {codes} if isinstance(codes, int) else set(codes)
    if p.timed_out:
        return failed(f"timed out after {p.seconds:.0f} s")
    if "Traceback (most recent call last)" in p.stderr:
        return failed(f"exit {p.rc} with a traceback: {p.error_line()}")
    if p.rc not in codes:
        out = sb.outside() if sb is not None else []
        where = f"; wrote outside: {', '.join(out[:2])}" if out else ""
        return failed(f"exit {p.rc}, expected {'/'.join(map(str, sorted(codes)))}{where}: "
                      f"{p.tail()[:160]}")
    if p.rc == 2:
        bad = message_problem(p, mention)
        if bad:
            return failed(bad)
    if sb is not None:
        out = sb.outside()
        if out:
            return failed(f"wrote outside the work dir: {', '.join(out[:3])}")
        if p.rc != 0 and keep_artifacts:
            touched = artifacts_touched(sb)
            if touched:
                return failed(f"exit {p.rc} but made/changed artifacts: {', '.join(touched[:3])}")
    return passed(f"exit {p.rc}")


def cli(pid: str, group: str, desc: str, args: Args, codes: int | Iterable[int] = 2,
        mention: Iterable[str] = (), setup: Setup = None, allow: Iterable[str] = (),
        timeout: float | None = None, extra: Callable[[Sandbox, Proc], Result | None] | None
        = None, env: dict | None = None) -> Probe:
    """A probe of one command: ``setup(sb)`` writes its inputs, then ``dlonid ARGS`` runs and
    :func:`expect` judges it; ``extra(sb, proc)`` may add a check (None: no objection)."""
    def fn(sb: Sandbox) -> Result:
        if setup:
            setup(sb)
        sb.allow(*allow)
        sb.rebase()
        a = list(args(sb) if callable(args) else args)
        p = sb.run(*a, timeout=timeout, env=env)
        r = expect(p, codes, sb, mention)
        if r.ok and extra is not None:
            more = extra(sb, p)
            if more is not None:
                return more
        return r
    return Probe(pid, group, desc, fn)
