"""The HTML report of a run folder: one self-contained file to send to a colleague.

``handlfd report RUN`` reads what a run folder holds (``handlfd demo``, ``process``,
``simulate``, ``adapt``) and writes ``RUN/report.html``: the recording summary, the
processing plots, the features with the segments found, the segmentation of every
method, the task program, the robot's run (success per object, path lengths, video) and
the adapted run. Images and videos are embedded (data URIs); no script, no network.
"""

from handlfd.report.html import REPORT_FILE, write_report

__all__ = ["REPORT_FILE", "write_report"]
