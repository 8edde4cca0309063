"""Reference runs, made once per session (or reused from ``--ref-dir`` when the code and the
harness are unchanged): what an uninterrupted stage gives, for the resume checks and as the
inputs of later stages' probes."""

from __future__ import annotations

import hashlib
import shutil
from pathlib import Path

from probes.harness import PROBE_STUDY, REPO, Sandbox, Settings

S = ["--study", "probe", "--workdir", "work"]
#: name -> (stages whose outputs it starts from, the command).
RECIPES: dict[str, tuple[tuple[str, ...], list[str]]] = {
    "collect": ((), ["collect", *S]),
    # long enough (several seconds) that a second run starts while it still holds its lock
    "collect_long": ((), ["collect", *S, "--n-trajectories", "40"]),
    "maps": (("collect",), ["fit-maps", *S]),
    "sindy": (("collect",), ["fit-sindy", *S]),
    "composite": (("collect", "sindy"), ["eval-composite", *S]),
    "install": ((), ["run-install", *S]),
    "report": (("collect", "maps", "sindy", "composite", "install"),
               ["report", *S, "--out", "work/report/index.html"]),
}
#: What each reference leaves in work/ that a probe may copy.
OUTPUTS = {"collect": ["dataset.h5", "collect.json"],
           "collect_long": ["dataset.h5", "collect.json"], "maps": ["maps"], "sindy": ["sindy"],
           "composite": ["composite"], "install": ["install"], "report": ["report"]}


class RefError(RuntimeError):
    """A reference run failed: the probes that need it cannot be judged."""


class Refs:
    """The session's reference runs under ``Settings.ref_dir``."""

    root: Path | None = None
    _done: dict[str, Path] = {}

    @classmethod
    def key(cls) -> str:
        """Hash of dlonid's code, the configs and the probe study: when to redo references."""
        h = hashlib.sha256(PROBE_STUDY.encode())
        for folder in ("dlonid",):  # the shipped configs are dlonid/configs/
            for p in sorted((REPO / folder).rglob("*")):
                if p.is_file() and p.suffix in {".py", ".yaml", ".j2"}:
                    h.update(str(p.relative_to(REPO)).encode() + p.read_bytes())
        return h.hexdigest()[:16]

    @classmethod
    def work(cls, name: str) -> Path:
        """The reference work directory of ``name`` (made on first use)."""
        if name in cls._done:
            return cls._done[name]
        assert cls.root is not None, "Refs.root is not set"
        deps, args = RECIPES[name]
        base = cls.root / cls.key() / name
        ok = base / "ok"
        if not ok.exists():
            sb = Sandbox(base)
            for d in deps:
                copy_outputs(cls.work(d), sb.work, d)
            p = sb.run(*args, timeout=max(Settings.timeout, 300))
            if p.rc != 0:
                raise RefError(f"reference {name} failed (exit {p.rc}): {p.tail()}")
            ok.write_text("ok\n")
        cls._done[name] = base / "sb" / "cwd" / "work"
        return cls._done[name]


def copy_outputs(src_work: Path, dst_work: Path, name: str) -> None:
    """Copy reference ``name``'s outputs from one work directory into another."""
    for rel in OUTPUTS[name]:
        s, d = src_work / rel, dst_work / rel
        d.parent.mkdir(parents=True, exist_ok=True)
        if s.is_dir():
            shutil.copytree(s, d, dirs_exist_ok=True)
        else:
            shutil.copy2(s, d)


def seed(sb: Sandbox, *names: str, into: Path | None = None) -> None:
    """Put the outputs of these references into the sandbox's work dir (or ``into``)."""
    for n in names:
        copy_outputs(Refs.work(n), into or sb.work, n)
