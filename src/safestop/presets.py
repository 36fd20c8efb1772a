"""Configurations shipped with the package: ``safestop reproduce --preset NAME``.

A preset is a YAML configuration under ``safestop/data/presets`` (``NAME.yaml``), read and
validated exactly like a file given to ``safestop study``: keys it does not set keep their
defaults. The cells of the fidelity study (:mod:`safestop.study.fidelity`) are presets too,
under ``presets/fidelity``. See docs/fidelity.md for what each one reads into the paper.
"""

from __future__ import annotations

from importlib import resources

from safestop.config import Config, ConfigError, load_config

_ROOT = "presets"


def _folder(sub: str = ""):
    folder = resources.files("safestop.data").joinpath(_ROOT)
    return folder.joinpath(sub) if sub else folder


def preset_names(sub: str = "") -> list[str]:
    """Names of the shipped presets (``sub="fidelity"``: the fidelity cells), sorted."""
    return sorted(p.name[:-5] for p in _folder(sub).iterdir() if p.name.endswith(".yaml"))


def preset_text(name: str, sub: str = "") -> str:
    """The YAML text of a preset (its comments say where each value comes from)."""
    return _file(name, sub).read_text()


def _file(name: str, sub: str):
    names = preset_names(sub)
    if not isinstance(name, str) or name not in names:
        where = f"{sub} " if sub else ""
        raise ConfigError(f"unknown {where}preset {name!r} (available: {', '.join(names)})")
    return _folder(sub).joinpath(f"{name}.yaml")


def load_preset(name: str, sub: str = "") -> Config:
    """Read and validate a shipped preset; :class:`ConfigError` names the preset and the field."""
    with resources.as_file(_file(name, sub)) as path:
        return load_config(path)
