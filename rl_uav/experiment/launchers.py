"""Where Hydra finds rl_uav's own launcher plugin (torch-free: the preflight checks use it too)."""

from __future__ import annotations

from pathlib import Path


def expose_launcher_plugin() -> None:
    """Put ``hydra_plugins/rl_uav_batched`` (``hydra/launcher=batched``) where Hydra's plugin scan
    looks: the ``hydra_plugins`` namespace's path. A wheel installs it there; an editable install
    maps it through an import hook that the scan (``pkgutil``) cannot list."""
    import importlib.util

    try:
        spec = importlib.util.find_spec("hydra_plugins.rl_uav_batched")
    except ImportError:
        return
    if spec is None or not spec.submodule_search_locations:
        return
    import hydra_plugins

    folder = str(Path(list(spec.submodule_search_locations)[0]).parent)
    if folder not in list(hydra_plugins.__path__):
        hydra_plugins.__path__.append(folder)
