"""The chain of stages, written once: a demonstration taught, adapted and run.

read -> process -> segment -> task program (+ each segment's DMP) -> adapt (relocation,
generated motions) -> simulate. The command line, the web application and the benchmarks
call these functions; the stages do the work. ::

    from handlfd import workflow

    taught = workflow.teach(workflow.read("rec1"))      # process, segment, program, DMPs
    result = workflow.simulate(taught)                  # segmented execution
    adapted = workflow.adapt(taught, {3: (0.05, 0.0, 0.0)})
    result = workflow.run(adapted)                      # the moved task on the robot

The chain is written here once, a module per part: :mod:`~handlfd.workflow.teach` (the
demonstration), :mod:`~handlfd.workflow.robot` (adapting and running the task),
:mod:`~handlfd.workflow.demo` (the bundled demonstration, end to end),
:mod:`~handlfd.workflow.batch` (many recordings, a run folder each and a summary; where they
run: :mod:`~handlfd.workflow.parallel`).
"""

from handlfd.workflow.batch import BatchResult, batch, find_recordings
from handlfd.workflow.demo import DEMO_MOVE, DemoRun, bundled_demo_path, demo
from handlfd.workflow.robot import (
    adapt,
    check_same_task,
    motion_source,
    run,
    simulate,
    write_adapted,
)
from handlfd.workflow.taught import MOTIONS, Adapted, Motion, Moves, Say, Taught
from handlfd.workflow.teach import (
    online_segmenter,
    process,
    program,
    read,
    segment,
    segment_online,
    teach,
    train_templates,
)

__all__ = [
    "DEMO_MOVE",
    "MOTIONS",
    "Adapted",
    "BatchResult",
    "DemoRun",
    "Motion",
    "Moves",
    "Say",
    "Taught",
    "adapt",
    "batch",
    "bundled_demo_path",
    "check_same_task",
    "demo",
    "find_recordings",
    "motion_source",
    "online_segmenter",
    "process",
    "program",
    "read",
    "run",
    "segment",
    "segment_online",
    "simulate",
    "teach",
    "train_templates",
    "write_adapted",
]
