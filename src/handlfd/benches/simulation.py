"""``handlfd bench simulation``: replay vs segmented execution (thesis table 4.1)."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from handlfd.errors import HandlfdError


def bench_simulation(
    out: Path,
    *,
    per_scenario: int = 3,
    noise: str = "realistic",
    seed_base: int = 9500,
    progress: Callable[[], None] | None = None,
) -> list[dict[str, Any]]:
    """Synthesize the four scenarios, segment them, execute both modes; one row per run."""
    from handlfd import workflow
    from handlfd.simulation.events import GraspRetry, PushResult
    from handlfd.synth import SCENARIOS, synthesize

    rows: list[dict[str, Any]] = []
    rates = (6.0, 12.0, 20.0, 30.0)
    for si, scenario in enumerate(SCENARIOS):
        for i in range(per_scenario):
            seed = seed_base + 100 * si + i
            syn = synthesize(scenario, seed=seed, noise=noise, hand_rate_hz=rates[(si + i) % 4])  # type: ignore[arg-type]
            taught = workflow.teach(syn.recording, with_program=False)
            for mode in ("replay", "segmented"):
                row: dict[str, Any] = {"scenario": scenario, "seed": seed, "mode": mode}
                try:
                    r = workflow.simulate(taught, mode=mode)  # type: ignore[arg-type]
                    pushes = [e for e in r.events if isinstance(e, PushResult)]
                    row.update(
                        success=r.success,
                        path_length_m=r.path_length_m,
                        correction_path_m=r.correction_path_m,
                        max_error_m=max(v["error_m"] for v in r.objects.values()),
                        realtime_factor=r.sim_time_s / r.wall_time_s,
                        push_errors_m=[e.error_m for e in pushes],
                        push_corrections=sum(e.corrections for e in pushes),
                        grasp_retries=sum(isinstance(e, GraspRetry) for e in r.events),
                    )
                except HandlfdError as exc:
                    row.update(
                        success=False,
                        path_length_m=float("nan"),
                        correction_path_m=float("nan"),
                        max_error_m=float("nan"),
                        realtime_factor=float("nan"),
                        error=str(exc),
                    )
                rows.append(row)
            if progress is not None:
                progress()
    return rows


def write_bench_simulation(rows: list[dict[str, Any]], out: Path, noise: str) -> str:
    """``simulation.md`` (table 4.1 per scenario: the segmented path without what corrections
    added, which is its own column; success rates) and ``simulation.json``."""
    lines = [
        f"## Simulation benchmark ({noise} noise)",
        "",
        "| scenario | replay path [m] | segmented path [m] | ratio | corrections [m] "
        "| replay success | segmented success | real-time factor (segmented) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    scenarios = sorted({r["scenario"] for r in rows})

    def pick(sc: str | None, mode: str, key: str) -> np.ndarray:
        return np.array(
            [r[key] for r in rows if r["mode"] == mode and (sc is None or r["scenario"] == sc)],
            dtype=float,
        )

    for sc in [*scenarios, None]:
        rp, sp = pick(sc, "replay", "path_length_m"), pick(sc, "segmented", "path_length_m")
        cp = pick(sc, "segmented", "correction_path_m")
        planned = sp - cp  # the task's own path (thesis table 4.1), corrections apart
        ratio = np.nanmean(planned / rp)
        lines.append(
            f"| {sc or 'all'} | {np.nanmean(rp):.3f} | {np.nanmean(planned):.3f} | "
            f"{100 * ratio:.1f} % | {np.nanmean(cp):.3f} | "
            f"{100 * np.mean(pick(sc, 'replay', 'success')):.0f} % | "
            f"{100 * np.mean(pick(sc, 'segmented', 'success')):.0f} % | "
            f"{np.nanmedian(pick(sc, 'segmented', 'realtime_factor')):.0f}x |"
        )
    pushes = [e for r in rows if r["mode"] == "segmented" for e in r.get("push_errors_m", [])]
    if pushes:
        corrections = sum(r.get("push_corrections", 0) for r in rows if r["mode"] == "segmented")
        retries = sum(r.get("grasp_retries", 0) for r in rows if r["mode"] == "segmented")
        lines += [
            "",
            f"Pushes (segmented, {len(pushes)}): final error median "
            f"{1000 * np.median(pushes):.1f} mm, p95 {1000 * np.percentile(pushes, 95):.1f} mm, "
            f"max {1000 * max(pushes):.1f} mm; {corrections} corrective pushes, "
            f"{retries} grasps made again.",
        ]
    text = "\n".join(lines) + "\n"
    (out / "simulation.md").write_text(text)
    (out / "simulation.json").write_text(
        json.dumps({"noise": noise, "rows": rows}, indent=1) + "\n"
    )
    return text
