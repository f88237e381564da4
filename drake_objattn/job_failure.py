"""The result slot of a job whose worker process died on every attempt
(executor.map_jobs returns it in the job's place, whichever engine ran it)."""

from __future__ import annotations

import dataclasses


@dataclasses.dataclass(frozen=True)
class JobFailure:
    """The result slot of a job whose worker died on every attempt."""

    index: int
    attempts: int
    reason: str
    job: str  # repr of the job, shortened

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


def short_repr(job, limit: int = 200) -> str:
    """repr(job), cut to `limit` characters (a JobFailure's `job`)."""
    text = repr(job)
    return text if len(text) <= limit else text[:limit] + "..."
