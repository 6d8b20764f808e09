"""``handlfd bench segmentation``: every segmentation method on synthesized recordings of
the four scenarios, against their truth (tables and charts)."""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from handlfd import workflow
from handlfd.recording import Labels
from handlfd.segmentation.api import load_templates
from handlfd.segmentation.candidates import candidate_cuts, candidate_recall
from handlfd.segmentation.metrics import evaluate, structure_problems
from handlfd.segmentation.templates import Templates


@dataclass(frozen=True)
class BenchResult:
    """Metrics per recording and method, and the aggregate table."""

    rows: list[dict[str, Any]]
    candidate_recall: list[tuple[float, float, int]] = field(default_factory=list)
    """Per recording: share of true boundaries with a tier-1 cut within 0.3 s, 0.5 s; cut count."""

    def table(self) -> dict[tuple[str, str], dict[str, float]]:
        out: dict[tuple[str, str], dict[str, float]] = {}
        keys = [k for k in self.rows[0]["metrics"]] if self.rows else []
        groups: dict[tuple[str, str], list[dict[str, float]]] = {}
        for r in self.rows:
            groups.setdefault((r["scenario"], r["method"]), []).append(r["metrics"])
            groups.setdefault(("average", r["method"]), []).append(r["metrics"])
        for g, ms in groups.items():
            out[g] = {k: float(np.mean([m[k] for m in ms])) for k in keys}
        return out


def bench_segmentation(
    out: Path,
    *,
    recordings_per_scenario: int = 6,
    noise: str = "realistic",
    seed_base: int = 9000,
    templates: Templates | None = None,
    charts: bool = True,
    progress: Callable[[], None] | None = None,
) -> BenchResult:
    """Synthesize the four scenarios, run every method, score them against the truth.

    Seeds ``seed_base + i`` are never used for templates or tuning; hand rates
    cycle through 4, 8, 12, 18, 24 and 30 Hz.
    """
    from handlfd.segmentation.plots import plot_segmentations
    from handlfd.synth import SCENARIOS, synthesize

    templates = templates or load_templates(None)
    rates = (4.0, 8.0, 12.0, 18.0, 24.0, 30.0)
    rows: list[dict[str, Any]] = []
    recalls: list[tuple[float, float, int]] = []
    for si, scenario in enumerate(SCENARIOS):
        for i in range(recordings_per_scenario):
            seed = seed_base + 100 * si + i
            rate = rates[(si + i) % len(rates)]
            syn = synthesize(scenario, seed=seed, noise=noise, hand_rate_hz=rate)  # type: ignore[arg-type]
            demo = workflow.process(syn.recording).demonstration
            cuts = candidate_cuts(demo).times(demo)
            true_cuts = np.array([seg.start for seg in syn.labels.segments[1:]])
            recalls.append(
                (
                    candidate_recall(cuts, true_cuts, 0.3),
                    candidate_recall(cuts, true_cuts, 0.5),
                    cuts.size,
                )
            )
            preds: list[tuple[str, Labels]] = [("ground truth", syn.labels)]
            for method, search in (
                ("finger", None),
                ("proximity", None),
                ("rules", None),
                ("hmm", "greedy"),
                ("hmm", "optimal"),
            ):
                t0 = time.perf_counter()
                labels = workflow.segment(
                    demo,
                    method=method,
                    search=search or "optimal",
                    templates=templates,  # type: ignore[arg-type]
                )
                elapsed = time.perf_counter() - t0
                name = method if search is None else f"hmm-{search}"
                preds.append((name, labels))
                rows.append(
                    {
                        "scenario": scenario,
                        "seed": seed,
                        "hand_rate_hz": rate,
                        "method": name,
                        "seconds": elapsed,
                        "metrics": evaluate(syn.labels, labels),
                        # Every rise its own segment, no segment spanning two (the truth's
                        # heights decide where the rises are).
                        "structure_problems": structure_problems(
                            labels, syn.truth.t, syn.truth.p_ref_tcp[:, 2]
                        ),
                    }
                )
            if charts:
                plot_segmentations(
                    preds,
                    out / f"{scenario}_seed{seed}.png",
                    title=f"{scenario}, seed {seed}, {rate:g} Hz, {noise} noise",
                )
            if progress is not None:
                progress()
    return BenchResult(rows, recalls)


def write_bench(result: BenchResult, out: Path, noise: str) -> str:
    """Write ``segmentation.md`` and ``segmentation.json``; returns the markdown."""
    table = result.table()
    methods = ["finger", "proximity", "rules", "hmm-greedy", "hmm-optimal"]
    scenarios = [*sorted({s for s, _ in table if s != "average"}), "average"]
    lines = [
        f"## Segmentation benchmark ({noise} noise)",
        "",
        "| scenario | method | frame acc. | edit | F1@10 | F1@25 | F1@50 "
        "| boundary P | boundary R | boundary F1 |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for sc in scenarios:
        for m in methods:
            r = table.get((sc, m))
            if r is None:
                continue
            skill_metrics = m not in ("finger", "proximity")
            cells = [
                f"{r['frame_accuracy']:.3f}" if skill_metrics else "-",
                f"{r['edit']:.1f}" if skill_metrics else "-",
                *(f"{r[k]:.3f}" if skill_metrics else "-" for k in ("f1@10", "f1@25", "f1@50")),
                f"{r['boundary_precision']:.3f}",
                f"{r['boundary_recall']:.3f}",
                f"{r['boundary_f1']:.3f}",
            ]
            lines.append(f"| {sc} | {m} | " + " | ".join(cells) + " |")
    structure = [
        f"{m} {sum(bool(r['structure_problems']) for r in result.rows if r['method'] == m)}"
        for m in ("rules", "hmm-greedy", "hmm-optimal")
        if any(r["method"] == m for r in result.rows)
    ]
    if structure:
        n = sum(r["method"] == "hmm-optimal" for r in result.rows)
        lines += [
            "",
            f"Structure (a rise inside another skill, or a segment spanning two rises), "
            f"recordings of {n}: " + ", ".join(structure) + ".",
        ]
    if result.candidate_recall:
        r = np.array(result.candidate_recall)
        lines += [
            "",
            f"Tier-1 candidate cuts: {r[:, 2].mean():.0f} per recording on average; recall "
            f"of the true boundaries {r[:, 0].mean():.3f} within 0.3 s, {r[:, 1].mean():.3f} "
            "within 0.5 s.",
        ]
    text = "\n".join(lines) + "\n"
    (out / "segmentation.md").write_text(text)
    (out / "segmentation.json").write_text(
        json.dumps(
            {
                "noise": noise,
                "rows": result.rows,
                "table": {f"{s}/{m}": v for (s, m), v in table.items()},
            },
            indent=1,
        )
        + "\n"
    )
    return text
