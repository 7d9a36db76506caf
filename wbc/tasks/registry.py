"""Task types by name: the open set a stack YAML's ``type:`` draws from.

A task type is one module: the :class:`~wbc.tasks.base.Task` subclass (its
error, Jacobian and rows, with the sign convention of :mod:`wbc.tasks.base`),
its configuration schema (a :class:`~wbc.config.task.TaskConfig` subclass) and
its docstring with the equation.  The module registers the pair under a name::

    @register_task("height", config=HeightConfig)
    class HeightTask(Task):
        ...

and ``type: height`` then works in any stack YAML: :func:`wbc.stack.build_stack`
validates the entry against ``HeightConfig`` (file, field and value in every
error) and builds the task with ``HeightTask.from_config``.  A user's task lives
in the user's own file: import it before loading the stack, or list it under
the stack YAML's ``plugins:`` (:func:`load_plugins`).  Nothing in ``wbc/``
changes.

The built-in types (``pose``, ``position``, ``orientation``, ``relative_pose``,
``com``, ``posture``, ``damping``, ``repulsion``, ``self_collision``) register
themselves when :mod:`wbc.tasks` is imported.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib
import importlib.util
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from pydantic import ValidationError, ValidationInfo
from pydantic_core import PydanticCustomError

from wbc.errors import ConfigError

if TYPE_CHECKING:
    from wbc.config.task import TaskConfig
    from wbc.tasks.base import Task

T = TypeVar("T", bound="type[Task]")

_TYPES: dict[str, type[Task]] = {}


def register_task(name: str, *, config: type[TaskConfig]) -> Callable[[T], T]:
    """Class decorator: register a task class under ``name`` with its schema.

    Sets ``cls.type_name`` and ``cls.Config``.  Registering another class under
    a name already taken is an error, except for the same class re-imported
    (same module and qualified name: e.g. a plugin file loaded twice).
    """
    from wbc.config.task import TaskConfig
    from wbc.tasks.base import Task

    if not isinstance(name, str) or not name.isidentifier():
        raise ValueError(f"a task type name must be an identifier, got {name!r}")
    if not (isinstance(config, type) and issubclass(config, TaskConfig)):
        raise TypeError(f"task type {name!r}: config must be a subclass of "
                        f"wbc.config.task.TaskConfig, got {config!r}")

    def deco(cls: T) -> T:
        if not (isinstance(cls, type) and issubclass(cls, Task)):
            raise TypeError(f"task type {name!r}: {cls!r} is not a subclass of wbc.tasks.Task")
        old = _TYPES.get(name)
        if old is not None and old is not cls and (old.__module__, old.__qualname__) != (
                cls.__module__, cls.__qualname__):
            raise ValueError(f"task type {name!r} is already registered by "
                             f"{old.__module__}.{old.__qualname__}")
        cls.type_name = name
        cls.Config = config
        _TYPES[name] = cls
        return cls

    return deco


def task_types() -> list[str]:
    """The registered type names, sorted."""
    return sorted(_TYPES)


def task_class(name: str) -> type[Task]:
    """The class registered as ``name``; a ``KeyError`` lists the known ones."""
    try:
        return _TYPES[name]
    except KeyError:
        raise KeyError(unknown_type_message(name)) from None


def type_of(task: object) -> str | None:
    """The registered name of ``task``'s own class, or None when its class is not
    registered itself (an unregistered subclass is not its parent's type)."""
    name = getattr(type(task), "type_name", None)
    return name if name is not None and _TYPES.get(name) is type(task) else None


def unknown_type_message(name: object) -> str:
    close = difflib.get_close_matches(str(name), list(_TYPES), n=3)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    return f"unknown task type{hint} known types: {', '.join(task_types())}"


def validate_task_config(data: Any, info: ValidationInfo | None = None) -> TaskConfig:
    """Validate one ``levels[i].tasks[j]`` entry against its type's schema.

    Used as the item validator of a level's ``tasks`` list: errors keep their
    place (``levels[1].tasks[0].gain``), an unknown ``type`` names the known
    ones."""
    from wbc.config.task import TaskConfig

    if isinstance(data, TaskConfig):
        return data
    if not isinstance(data, dict):
        raise PydanticCustomError("task_mapping", "a task is a mapping with a 'type' key")
    if "type" not in data:
        raise ValidationError.from_exception_data("TaskConfig", [{
            "type": PydanticCustomError(
                "missing_type", "missing: every task needs a 'type' (known types: {known})",
                {"known": ", ".join(task_types())}),
            "loc": ("type",), "input": data}])
    name = data["type"]
    cls = _TYPES.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ValidationError.from_exception_data("TaskConfig", [{
            "type": PydanticCustomError("unknown_task_type", "{msg}",
                                        {"msg": unknown_type_message(name)}),
            "loc": ("type",), "input": name}])
    ctx = info.context if info is not None else None
    return cls.Config.model_validate(data, context=ctx)


# ------------------------------------------------------------------ plugins
def load_plugins(specs: list[str], base_dir: Path, file: str | Path | None = None,
                 field: str = "plugins") -> None:
    """Import the modules that register a stack's own task types.

    Each spec is a ``.py`` file (relative to ``base_dir``, the stack file's
    folder) or an importable module name (``mypkg.tasks``).  A file is imported
    once per process (under a name derived from its absolute path).  A missing
    file, a module that does not import or a plugin that raises is a
    :class:`ConfigError` naming the file and ``plugins[i]``.
    """
    for i, spec in enumerate(specs):
        where = f"{field}[{i}]"
        try:
            if spec.endswith(".py"):
                _import_file((base_dir / spec).resolve(), spec, file, where)
            else:
                importlib.import_module(spec)
        except ConfigError:
            raise
        except ModuleNotFoundError as exc:
            raise ConfigError(f"cannot import the plugin: {exc}", file=file, field=where,
                              value=spec) from None
        except Exception as exc:  # the plugin's own error, reported where it was listed
            raise ConfigError(f"the plugin failed on import: {type(exc).__name__}: {exc}",
                              file=file, field=where, value=spec) from None


def _import_file(path: Path, spec: str, file: str | Path | None, where: str) -> None:
    if not path.is_file():
        raise ConfigError("plugin file not found (relative to the stack file)", file=file,
                          field=where, value=spec)
    mod_name = "wbc_plugin_" + path.stem + "_" + hashlib.sha1(
        str(path).encode()).hexdigest()[:10]
    if mod_name in sys.modules:
        return
    s = importlib.util.spec_from_file_location(mod_name, path)
    if s is None or s.loader is None:  # pragma: no cover - a .py file always has a loader
        raise ConfigError("not an importable Python file", file=file, field=where, value=spec)
    module = importlib.util.module_from_spec(s)
    sys.modules[mod_name] = module
    try:
        s.loader.exec_module(module)
    except BaseException:
        del sys.modules[mod_name]
        raise
