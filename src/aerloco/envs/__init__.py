"""The batched locomotion env: reset/step, observations, commands, terminations, randomisation."""

import contextlib
import io
import re

_WARP_NOTICE = re.compile(r"Failed to import (mujoco_)?warp: No module named .*")


def without_warp_notice(printed: str) -> str:
    """What `mujoco.mjx` printed at import, less its notices that the optional Warp backend is missing."""
    return "".join(line for line in printed.splitlines(True) if not _WARP_NOTICE.fullmatch(line.strip()))


def _import_mjx_quietly() -> None:
    """mujoco-mjx 3.17 prints 'Failed to import warp' twice on stdout when MuJoCo Warp is not installed.
    aerloco runs MJX's JAX backend, so on every command those lines were noise that read like an error;
    anything else the import prints still reaches stdout."""
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        import mujoco.mjx  # noqa: F401
    print(without_warp_notice(printed.getvalue()), end="")


_import_mjx_quietly()
