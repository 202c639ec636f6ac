"""Many clips at once: a manifest's jobs on local worker processes or a Ray cluster.

>>> summary = lipgl.batch.run("jobs.jsonl", "out/", jobs=2)        # doctest: +SKIP
>>> summary.done, summary.failed, summary.skipped                 # doctest: +SKIP

See :func:`lipgl.batch.run.run` and :mod:`lipgl.batch.manifest` (the format).
"""

from lipgl.batch.jobs import JobResult
from lipgl.batch.manifest import Job, ManifestError, Options, load_manifest
from lipgl.batch.run import BatchSummary, run

__all__ = ["BatchSummary", "Job", "JobResult", "ManifestError", "Options", "load_manifest", "run"]
