"""The ``handlfd`` command: a thin layer over the stages.

Exit status: 0 success, 2 bad input (one sentence on stderr, also for an unknown or
missing option), 3 the simulated task ran and failed, 1 internal error.
Progress bars and messages go to stderr; results (tables, JSON) to stdout.
"""

from __future__ import annotations

import importlib
import sys

import typer

from handlfd.cli.common import app, bundled_demo_path, err_console, out_console, styled
from handlfd.errors import HandlfdError

# The verbs, a module per group, registered in the order --help lists them.
_GROUPS = ("recordings", "demonstrations", "robot", "batch", "datasets", "benches", "apps", "info")
for _group in _GROUPS:
    importlib.import_module(f"handlfd.cli.{_group}")

# The options of ``handlfd`` itself (--version) before any verb.
app.callback()(importlib.import_module("handlfd.cli.info").root_options)

__all__ = ["app", "bundled_demo_path", "err_console", "main", "out_console"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    try:
        status = app(args=argv, prog_name="handlfd", standalone_mode=False)
    except HandlfdError as exc:
        err_console.print(
            styled(("handlfd: error:", "bold red"), f" {exc}"), highlight=False, soft_wrap=True
        )
        return 2
    except typer.Exit as exc:
        return int(exc.exit_code)
    except (typer.Abort, KeyboardInterrupt):
        err_console.print("aborted")
        return 130
    except Exception as exc:
        # Usage errors of typer's (vendored) click: an unknown, missing or malformed option.
        if callable(getattr(exc, "format_message", None)) and isinstance(
            getattr(exc, "exit_code", None), int
        ):
            if type(exc).__name__ == "NoArgsIsHelpError":  # a group without a verb: its help
                exc.show(file=sys.stderr)  # type: ignore[attr-defined]
                return int(exc.exit_code)  # type: ignore[attr-defined]
            err_console.print(
                styled(("handlfd: error:", "bold red"), f" {_usage_sentence(exc)}"),
                highlight=False,
                soft_wrap=True,
            )
            return 2
        err_console.print_exception()
        err_console.print(
            styled(
                ("handlfd: internal error", "bold red"),
                " (please report it with the trace above)",
            )
        )
        return 1
    return status if isinstance(status, int) else 0


def _usage_sentence(exc: Exception) -> str:
    """Click's usage message as one sentence that points to the verb's ``--help``."""
    message = " ".join(str(exc.format_message()).split()).rstrip(".")  # type: ignore[attr-defined]
    message = message[:1].lower() + message[1:]
    names = []
    ctx = getattr(exc, "ctx", None)
    while ctx is not None:
        names.append(ctx.info_name if ctx.parent is not None else "handlfd")
        ctx = ctx.parent
    verb = " ".join(reversed(names)) or "handlfd"
    return f"{message}; see `{verb} --help`."


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
