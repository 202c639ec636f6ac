"""Many clips at once: a manifest's jobs on local worker processes or a Ray cluster.

>>> import json, tempfile
>>> from pathlib import Path
>>> import lipgl.batch
>>> from lipgl.demo import demo_dir
>>> work = Path(tempfile.mkdtemp())
>>> line = {"bases": str(demo_dir() / "face_a"), "output": "hello.mp4",
...         "track": str(demo_dir() / "konnichiwa.track.json")}
>>> _ = (work / "jobs.jsonl").write_text(json.dumps(line))  # one JSON object a line
>>> summary = lipgl.batch.run(work / "jobs.jsonl", work / "out", jobs=1)
>>> summary.done, summary.failed, summary.skipped
(1, 0, 0)
>>> (work / "out" / "hello.mp4").is_file()
True

See :func:`lipgl.batch.run.run` and :mod:`lipgl.batch.manifest` (the format).
"""

from lipgl.batch.jobs import JobResult
from lipgl.batch.manifest import Job, ManifestError, Options, load_manifest
from lipgl.batch.run import BatchSummary, run

__all__ = ["BatchSummary", "Job", "JobResult", "ManifestError", "Options", "load_manifest", "run"]
