"""The embodiment registry: names to adapter classes.

Our robots register when :mod:`embodiments` is imported. A robot in another package registers through
the entry-point group ``autoop.embodiments`` in its own ``pyproject.toml``::

    [project.entry-points."autoop.embodiments"]
    myrobot = "mypackage.robot:MyRobot"

and is found by :func:`get` and :func:`names` without any edit here.
"""

from __future__ import annotations

from collections.abc import Callable
from importlib.metadata import entry_points

from embodiments.contract import Embodiment
from interface import UnknownNameError

ENTRY_POINT_GROUP = "autoop.embodiments"


class Registry:
    """Adapter classes by name; built-ins registered explicitly, plug-ins loaded lazily from entry points."""

    def __init__(self, group: str = ENTRY_POINT_GROUP) -> None:
        self._classes: dict[str, type[Embodiment]] = {}
        self._group = group
        self._plugins_loaded = False

    def register(self, cls: type[Embodiment], name: str | None = None) -> type[Embodiment]:
        key = name or getattr(cls, "name", None)
        if not key:
            raise ValueError(f"{cls.__name__} has no registry name (set the class attribute `name`)")
        if not (isinstance(cls, type) and issubclass(cls, Embodiment)):
            raise TypeError(f"{cls!r} is not an embodiments.Embodiment subclass")
        existing = self._classes.get(key)
        if existing is not None and existing is not cls:
            raise ValueError(f"embodiment name {key!r} is taken by {existing.__module__}.{existing.__qualname__}")
        self._classes[key] = cls
        return cls

    def _load_plugins(self) -> None:
        if self._plugins_loaded:
            return
        self._plugins_loaded = True
        for ep in entry_points(group=self._group):
            if ep.name in self._classes:
                continue
            try:
                cls = ep.load()
            except Exception as e:  # a broken plug-in must not break the built-ins; say which one
                raise RuntimeError(f"embodiment plug-in {ep.name!r} ({ep.value}) failed to load: {e}") from e
            self.register(cls, ep.name)

    def names(self) -> list[str]:
        self._load_plugins()
        return sorted(self._classes)

    def get(self, name: str) -> type[Embodiment]:
        if name not in self._classes:
            self._load_plugins()
        try:
            return self._classes[name]
        except KeyError:
            raise UnknownNameError("embodiment", name, sorted(self._classes)) from None


REGISTRY = Registry()


def register(cls: type[Embodiment]) -> type[Embodiment]:
    """Class decorator: ``@embodiments.register`` on an Embodiment subclass with a ``name``."""
    return REGISTRY.register(cls)


def get(name: str) -> type[Embodiment]:
    """The adapter class registered as ``name``."""
    return REGISTRY.get(name)


def names() -> list[str]:
    """Every registered embodiment name (built-ins and plug-ins)."""
    return REGISTRY.names()


def make(name: str, **kwargs) -> Embodiment:
    """An instance of the embodiment ``name``."""
    factory: Callable[..., Embodiment] = get(name)
    return factory(**kwargs)
