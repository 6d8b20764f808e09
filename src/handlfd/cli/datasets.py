"""``handlfd export lerobot``: simulated runs (or the demonstrations they reproduced) as a
LeRobot dataset."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from handlfd.cli.common import out_console
from handlfd.cli.recordings import export_app


@export_app.command("lerobot")
def export_lerobot_cmd(
    runs: Annotated[
        list[Path],
        typer.Argument(metavar="RUN...", help="Run folders of handlfd simulate / demo / adapt."),
    ],
    out: Annotated[Path, typer.Option("--out", "-o", help="Dataset folder (created).")],
    source: Annotated[
        str,
        typer.Option(
            help="robot (the simulated arm: joints, gripper, TCP, cubes, video) or "
            "demonstration (the hand's TCP pose and aperture)."
        ),
    ] = "robot",
    force: Annotated[bool, typer.Option(help="Replace an existing dataset folder.")] = False,
) -> None:
    """Runs -> a LeRobotDataset v3.0 folder, one episode a run, the skill of every frame as
    its subtask."""
    from handlfd.errors import HandlfdError
    from handlfd.export.episodes import read_episode
    from handlfd.export.lerobot import require_pyarrow, write_dataset
    from handlfd.outputs import staged_output

    if source not in ("robot", "demonstration"):
        raise HandlfdError(f"--source must be robot or demonstration, not {source!r}.")
    require_pyarrow()  # the extra asked for before any run is read
    episodes = [read_episode(run, source) for run in runs]  # type: ignore[arg-type]
    with staged_output(out, force=force) as stage:
        info = write_dataset(episodes, stage)
    video = "with video" if info["video_path"] else "no video"
    n = info["total_episodes"]
    out_console.print(
        f"LeRobot dataset -> {out}: {n} episode{'s' if n != 1 else ''}, "
        f"{info['total_frames']} frames at {info['fps']} fps ({source}, {video})"
    )
