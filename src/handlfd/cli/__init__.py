"""The ``handlfd`` command: a thin layer over the stages.

Exit status: 0 success, 2 bad input (one sentence on stderr), 1 internal error.
Progress bars and messages go to stderr; results (tables, JSON) to stdout.
"""

from __future__ import annotations

import importlib
import sys

import typer

from handlfd.cli.common import app, bundled_demo_path, err_console, out_console, styled
from handlfd.errors import HandlfdError

# The verbs, a module per group, registered in the order --help lists them.
for _group in ("recordings", "demonstrations", "robot", "benches", "apps", "info"):
    importlib.import_module(f"handlfd.cli.{_group}")

# The options of ``handlfd`` itself (--version) before any verb.
app.callback()(importlib.import_module("handlfd.cli.info").root_options)

__all__ = ["app", "bundled_demo_path", "err_console", "main", "out_console"]


def main(argv: list[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    try:
        status = app(args=argv, standalone_mode=False)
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
        # Usage errors of typer's (vendored) click carry their own message and exit code.
        if callable(getattr(exc, "show", None)) and isinstance(
            getattr(exc, "exit_code", None), int
        ):
            exc.show(file=sys.stderr)
            return int(exc.exit_code)
        err_console.print_exception()
        err_console.print(
            styled(
                ("handlfd: internal error", "bold red"),
                " (please report it with the trace above)",
            )
        )
        return 1
    return status if isinstance(status, int) else 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
