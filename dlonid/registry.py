"""The one registry mechanism of interchangeable parts (output models, planners): each part is
a module that registers a spec with a ``name`` and a ``build`` callable once, at import; the
registry imports its module list on first use and lists the specs in that list's order."""

from __future__ import annotations

import importlib
from typing import Any, Generic, Protocol, TypeVar

from dlonid.errors import ConfigError


class Spec(Protocol):
    """What a registered spec has: a unique name and the callable that builds the part."""

    @property
    def name(self) -> str: ...

    @property
    def build(self) -> Any: ...


S = TypeVar("S", bound=Spec)


class Registry(Generic[S]):
    """Specs of one kind of part, by name.

    Parameters
    ----------
    kind : what the parts are, for messages ("model", "planner").
    modules : the modules whose import registers the parts, in listing order.
    """

    def __init__(self, kind: str, modules: tuple[str, ...]) -> None:
        self.kind, self.modules = kind, modules
        self._specs: dict[str, S] = {}

    def register(self, spec: S) -> S:
        """Add ``spec`` (its module calls this once, at import); returns it.

        Raises
        ------
        ValueError : another spec of that name is registered.
        """
        if spec.name in self._specs and self._specs[spec.name] is not spec:
            raise ValueError(f"{self.kind} {spec.name!r} is already registered")
        self._specs[spec.name] = spec
        return spec

    def loaded(self) -> dict[str, S]:
        """Every spec, in :attr:`modules` order (then registration order), whatever order the
        modules happened to be imported in."""
        for module in self.modules:  # imported on first use: importing it registers its parts
            importlib.import_module(module)

        def rank(item: tuple[int, S]) -> tuple[int, int]:
            mod = getattr(item[1].build, "__module__", "")
            return (self.modules.index(mod) if mod in self.modules else len(self.modules),
                    item[0])

        return {s.name: s for _, s in sorted(enumerate(self._specs.values()), key=rank)}

    def get(self, name: str) -> S:
        """The spec ``name``.

        Raises
        ------
        ConfigError : no spec of that name; the message lists the registered ones.
        """
        found = self.loaded()
        if name not in found:
            raise ConfigError(f"unknown {self.kind} {name!r}; registered: {', '.join(found)}")
        return found[name]


__all__ = ["Registry", "Spec"]
