"""handlfd bench: benchmarks that synthesize their data and print tables."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from handlfd.cli.common import (
    Noise,
    _progress,
    app,
)

bench_app = typer.Typer(
    help="Benchmarks that synthesize their data and print tables.", no_args_is_help=True
)
app.add_typer(bench_app, name="bench")


@bench_app.command("segmentation")
def bench_segmentation_cmd(
    out: Annotated[
        Path, typer.Option("--out", "-o", help="Folder for the tables and charts (created).")
    ],
    per_scenario: Annotated[int, typer.Option(help="Recordings per scenario.")] = 6,
    noise: Annotated[
        Noise, typer.Option(help="Noise of the synthesized recordings.")
    ] = Noise.realistic,
    seed_base: Annotated[
        int, typer.Option(help="First seed (never used for templates or tuning).")
    ] = 9000,
    templates: Annotated[
        Path | None, typer.Option(help="Template file (default: shipped).")
    ] = None,
    charts: Annotated[bool, typer.Option(help="Write one chart per recording.")] = True,
    force: Annotated[bool, typer.Option(help="Replace an existing output folder.")] = False,
) -> None:
    """All segmentation methods on the four scenarios against ground truth (thesis chapter 4)."""
    import logging

    from handlfd.benches.segmentation import bench_segmentation, write_bench
    from handlfd.outputs import staged_output
    from handlfd.segmentation.api import load_templates

    logging.getLogger("hmmlearn").setLevel(logging.ERROR)
    tpl = load_templates(templates)
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("segmentation benchmark", total=4 * per_scenario)
        result = bench_segmentation(
            stage,
            recordings_per_scenario=per_scenario,
            noise=noise.value,
            seed_base=seed_base,
            templates=tpl,
            charts=charts,
            progress=lambda: bar.advance(task),
        )
        text = write_bench(result, stage, noise.value)
    typer.echo(text)


@bench_app.command("simulation")
def bench_simulation_cmd(
    out: Annotated[Path, typer.Option("--out", "-o", help="Folder for the tables (created).")],
    per_scenario: Annotated[int, typer.Option(help="Recordings per scenario.")] = 3,
    noise: Annotated[
        Noise, typer.Option(help="Noise of the synthesized recordings.")
    ] = Noise.realistic,
    seed_base: Annotated[int, typer.Option(help="First seed.")] = 9500,
    force: Annotated[bool, typer.Option(help="Replace an existing output folder.")] = False,
) -> None:
    """Replay vs segmented execution of the four scenarios: path lengths, success (table 4.1)."""
    from handlfd.benches.simulation import bench_simulation, write_bench_simulation
    from handlfd.outputs import staged_output
    from handlfd.simulation.video import ensure_offscreen_gl

    ensure_offscreen_gl()
    with staged_output(out, force=force) as stage, _progress() as bar:
        task = bar.add_task("simulation benchmark", total=4 * per_scenario)
        rows = bench_simulation(
            stage,
            per_scenario=per_scenario,
            noise=noise.value,
            seed_base=seed_base,
            progress=lambda: bar.advance(task),
        )
        text = write_bench_simulation(rows, stage, noise.value)
    typer.echo(text)
